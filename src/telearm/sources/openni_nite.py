"""OpenNI2 + NiTE2, the paper's own tracking stack: skeletons from NiTE's user tracker.

Through the ``openni`` package (PyPI, ctypes bindings; ``pip install 'telearm[openni]'``). The runtimes are
the user's: OpenNI2 (``libOpenNI2.so``, also Debian's ``libopenni2-0``) and NiTE2 (``libNiTE2.so`` with its
``NiTE2`` data folder; not on PyPI nor in Debian). The bindings look for them in ``OPENNI2_REDIST`` and
``NITE2_REDIST`` (or their ``...64`` variants), the working directory and the system library folders.
Whatever is missing stops the source when it is opened, with the bindings' own list of what they tried.

``--source openni:`` follows the first connected device; ``--source openni:session.oni`` an OpenNI
recording (played by OpenNI2's file device, NiTE tracks on it as on a live sensor).

Conventions (once, here):

* Joints: NiTE2's 15 as :data:`telearm.skeleton.NITE2` (NiTE's "hand" is the forearm's palm end).
* Units: NiTE gives millimetres; we give metres.
* Axes: NiTE's world coordinates follow the depth stream. With it mirrored (OpenNI2's default for PrimeSense
  and Kinect devices) they are the Kinect SDK's: x toward the sensor's left, y up, z away from the sensor.
  A person facing the sensor then has ``(right shoulder - left shoulder) x up`` pointing away from it (it
  does on every frame of the real Kinect v1 and v2 recordings we test on). The source checks this on the
  first tracked frames; if it finds the opposite, the stream is unmirrored and x is negated from then on, so
  that the angles are not reflected (:attr:`NiteSource.flipped_x`). The check assumes the operator faces
  the sensor, as the paper's does.
* Confidence: NiTE's ``positionConfidence`` (0, 0.5 or 1 in practice), as the Kinect's tracking state.
* Users: the first user whose skeleton is tracked is followed until NiTE loses it; then the next one.
  A frame without a tracked user is an untracked skeleton (every joint missing), so the servos hold.
* Time: NiTE's frame timestamp (microseconds, the device's clock), from the first frame.

Not run against a real NiTE runtime here (none is installable on this machine); the tests drive the same
code with frames shaped like the bindings' and check the bindings' real error when the runtime is absent.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.errors import ExtraMissingError, SourceError
from telearm.skeleton import NITE2, Skeleton

FloatArray = NDArray[np.float64]

INSTALL_HINT = "the OpenNI2/NiTE2 source needs the optional extra: pip install 'telearm[openni]'"
RUNTIME_HINT = (
    "install OpenNI2 and NiTE2 and point OPENNI2_REDIST and NITE2_REDIST at the folders holding "
    "libOpenNI2.so and libNiTE2.so (or stream NiTE's joints to udp://, see docs/formats.md)"
)

_SL, _SR = NITE2.index("ShoulderLeft"), NITE2.index("ShoulderRight")
_NECK, _HL, _HR = NITE2.index("Neck"), NITE2.index("HipLeft"), NITE2.index("HipRight")


def _import() -> tuple[Any, Any]:
    try:
        from openni import nite2, openni2
    except ImportError as e:
        raise ExtraMissingError(f"{INSTALL_HINT} ({e})") from e
    return openni2, nite2


def facing(positions: FloatArray, confidence: FloatArray) -> float:
    """``((R - L) x up) . mid_hips``: > 0 for a person facing the sensor in the Kinect convention, < 0 in
    an unmirrored (x-negated) stream, NaN if the torso is not tracked."""
    need = [_SL, _SR, _NECK, _HL, _HR]
    if np.any(confidence[need] <= 0) or not np.all(np.isfinite(positions[need])):
        return float("nan")
    hips = 0.5 * (positions[_HL] + positions[_HR])
    across = positions[_SR] - positions[_SL]
    up = positions[_NECK] - hips
    return float(np.dot(np.cross(across, up), hips))


def nite_skeleton(t: float, joints: Sequence[Any], flip_x: bool = False) -> Skeleton:
    """A :class:`Skeleton` from NiTE's 15 joints (objects with ``position.x/y/z`` in mm and
    ``positionConfidence``), in metres; ``flip_x`` negates x (an unmirrored stream)."""
    if len(joints) != len(NITE2):
        raise ValueError(f"NiTE skeleton: expected {len(NITE2)} joints, got {len(joints)}")
    pos = np.array([(j.position.x, j.position.y, j.position.z) for j in joints], dtype=np.float64) / 1000.0
    conf = np.clip(np.array([j.positionConfidence for j in joints], dtype=np.float64), 0.0, 1.0)
    bad = ~np.all(np.isfinite(pos), axis=1) | ~np.isfinite(conf)
    conf = np.where(bad, 0.0, conf)
    pos[bad] = np.nan
    if flip_x:
        pos[:, 0] = -pos[:, 0]
    return Skeleton(t, pos, conf, NITE2)


def _untracked(t: float) -> Skeleton:
    return Skeleton(t, np.full((len(NITE2), 3), np.nan), np.zeros(len(NITE2)), NITE2)


class NiteSource:
    """Skeletons from NiTE2's user tracker on a device (``device=None``) or an ``.oni`` recording.

    ``max_frames`` stops after that many frames; ``check_frames`` tracked frames decide the axes (see the
    module docstring). Opening it loads the runtimes and the device: errors surface here, before a serial
    port is opened.
    """

    def __init__(
        self, device: str | None = None, max_frames: int | None = None, check_frames: int = 15, api: Any = None
    ) -> None:
        self.openni2, self.nite2 = api if api is not None else _import()
        self.max_frames = max_frames
        self.check_frames = max(1, int(check_frames))
        self.flipped_x: bool | None = None  #: decided after ``check_frames`` tracked frames
        self.frames_read = 0
        self.frames_tracked = 0
        self._votes: list[float] = []
        self._stop = False
        try:
            self.nite2.initialize()
        except Exception as e:  # the bindings' InitializationError lists every path they tried
            raise ExtraMissingError(f"OpenNI2/NiTE2 runtime not found: {e}\n{RUNTIME_HINT}") from e
        try:
            dev = self.openni2.Device.open_file(device) if device else self.openni2.Device.open_any()
            self.tracker = self.nite2.UserTracker(dev)
        except Exception as e:
            what = f"recording {device}" if device else "OpenNI device"
            raise SourceError(f"cannot open the {what}: {e}") from e
        self._device = dev

    def stop(self) -> None:
        self._stop = True

    def _flip(self, skeleton: Skeleton) -> bool:
        """The axes: the majority of the first ``check_frames`` tracked frames' facing signs; until it is
        decided, each frame's own sign."""
        if self.flipped_x is not None:
            return self.flipped_x
        f = facing(skeleton.positions, skeleton.confidence)
        if np.isfinite(f) and f != 0.0:
            self._votes.append(f)
        if len(self._votes) >= self.check_frames:
            self.flipped_x = sum(v < 0 for v in self._votes) > len(self._votes) / 2
            return self.flipped_x
        return bool(np.isfinite(f) and f < 0.0)

    def __iter__(self) -> Iterator[Skeleton]:
        tracked_state = self.nite2.SkeletonState.NITE_SKELETON_TRACKED
        following: int | None = None
        t0: float | None = None
        try:
            while not self._stop and (self.max_frames is None or self.frames_read < self.max_frames):
                frame = self.tracker.read_frame()
                self.frames_read += 1
                t0 = frame.timestamp if t0 is None else t0
                t = (frame.timestamp - t0) / 1e6
                chosen = None
                for user in frame.users:
                    if user.is_new():
                        self.tracker.start_skeleton_tracking(user.id)
                    elif user.is_lost():
                        following = None if user.id == following else following
                    elif user.skeleton.state == tracked_state and following in (None, user.id):
                        following, chosen = user.id, user
                if chosen is None:
                    yield _untracked(t)
                    continue
                self.frames_tracked += 1
                skeleton = nite_skeleton(t, chosen.skeleton.joints)
                if self._flip(skeleton):
                    skeleton = nite_skeleton(t, chosen.skeleton.joints, flip_x=True)
                yield skeleton
        finally:
            self.nite2.unload()
            self.openni2.unload()
