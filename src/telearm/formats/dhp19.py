"""DHP19 Vicon motion capture (``S*_*_*.mat``): 13 joints, millimetres, z up, 100 frames/s.

Each file holds one struct ``XYZPOS`` whose fields are the joints, each a (T, 3) array; the field names and
their order, read from the files in ../shared/data, are head, shoulderR, shoulderL, elbowR, elbowL, hipL, hipR,
handR, handL, kneeR, kneeL, footR, footL. The reader looks fields up by name, so another order also works.
In those files the left-side markers are at larger x and the head is at larger z (up), so the person faces
-y. Converted to metres and to the Kinect convention (y up, person facing -z, left at smaller x) by the
proper rotation ``(x, y, z)_kinect = (-x, z, y)_dhp19 / 1000``. The "hand" markers map onto the canonical
Hand joints: there is no separate wrist marker. DHP19's Vicon runs at 100 frames/s (the dataset's paper);
the files carry no timestamps, so the rate is a parameter.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.formats._common import PathArg, frame_times, present
from telearm.formats.errors import FormatError
from telearm.skeleton import JointSet, SkeletonSequence

#: The DHP19 Vicon capture rate (Calabrese et al., DHP19, CVPR workshops 2019: 100 Hz).
FRAME_RATE = 100.0

DHP19_NAMES: tuple[str, ...] = (
    "head", "shoulderR", "shoulderL", "elbowR", "elbowL", "hipL", "hipR",
    "handR", "handL", "kneeR", "kneeL", "footR", "footL",
)  # fmt: skip
DHP19 = JointSet(
    "dhp19",
    DHP19_NAMES,
    {
        "head": "Head", "shoulderR": "ShoulderRight", "shoulderL": "ShoulderLeft",
        "elbowR": "ElbowRight", "elbowL": "ElbowLeft", "hipL": "HipLeft", "hipR": "HipRight",
        "handR": "HandRight", "handL": "HandLeft", "kneeR": "KneeRight", "kneeL": "KneeLeft",
        "footR": "FootRight", "footL": "FootLeft",
    },
)  # fmt: skip

#: DHP19 Vicon axes (z up, facing -y, left at +x) to Kinect axes (y up, facing -z, left at -x).
DHP19_TO_KINECT = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def _load(path: PathArg) -> dict[str, Any]:
    import scipy.io  # here: it takes seconds to import, and every reader of any format imports this module

    try:
        return scipy.io.loadmat(str(path))
    except FileNotFoundError:
        raise
    except Exception as e:  # scipy raises ValueError, TypeError, MatReadError... for a file it cannot read
        raise FormatError(path, "header", "a MATLAB .mat file", f"{type(e).__name__}: {e}") from None


def read_dhp19(path: PathArg, *, frame_rate: float = FRAME_RATE) -> SkeletonSequence:
    """Read a DHP19 ``XYZPOS`` file into metres, Kinect convention; NaN or all-zero markers get confidence 0."""
    mat = _load(path)
    if "XYZPOS" not in mat:
        found = ", ".join(sorted(k for k in mat if not k.startswith("__"))) or "no variables"
        raise FormatError(path, "variable XYZPOS", "a struct XYZPOS with 13 joint fields", found)
    struct = mat["XYZPOS"]
    fields = struct.dtype.names or ()
    if struct.size != 1 or not fields:
        found = f"{struct.dtype} {struct.shape}"
        raise FormatError(path, "variable XYZPOS", "a 1x1 struct of joint fields", found)
    unknown = [f for f in fields if f not in DHP19_NAMES]
    if unknown:
        raise FormatError(path, f"XYZPOS.{unknown[0]}", f"one of the joints {', '.join(DHP19_NAMES)}", unknown[0])
    missing = [n for n in DHP19_NAMES if n not in fields]
    if missing:
        expected = f"a field for each of the {len(DHP19_NAMES)} joints"
        raise FormatError(path, "variable XYZPOS", expected, f"no field {missing[0]}")
    arrays: list[NDArray[np.float64]] = []
    for name in DHP19_NAMES:
        a = np.asarray(struct[name].flat[0])
        if a.ndim != 2 or a.shape[1] != 3 or not np.issubdtype(a.dtype, np.number):
            raise FormatError(path, f"XYZPOS.{name}", "a (frames, 3) numeric array", f"{a.dtype} {a.shape}")
        if arrays and a.shape[0] != arrays[0].shape[0]:
            raise FormatError(
                path, f"XYZPOS.{name}", f"{arrays[0].shape[0]} frames like XYZPOS.head", f"{a.shape[0]}"
            )
        arrays.append(a.astype(np.float64))
    raw = np.stack(arrays, axis=1)
    if raw.shape[0] == 0:
        raise FormatError(path, "XYZPOS.head", "at least one frame", "none")
    positions = raw @ DHP19_TO_KINECT.T / 1000.0
    conf = present(raw).astype(np.float64)
    return SkeletonSequence(frame_times(raw.shape[0], frame_rate, path), positions, conf, DHP19, str(path))
