"""ROS 2 messages in a session MCAP, without ROS installed: ``sensor_msgs/msg/JointState`` as CDR.

The message definition and its CDR encoding come from ``rosbags``' type store (the ``[ros2]`` extra), so
the bytes and the ``ros2msg`` schema text are what ``ros2 bag`` and Foxglove expect; this module only
fills the message.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import Any

from telearm.errors import ExtraMissingError

JOINT_STATE = "sensor_msgs/msg/JointState"
INSTALL_HINT = "ROS 2 messages need the ros2 extra: .venv/bin/pip install -e '.[ros2]'"


@cache
def _typestore() -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:
        raise ExtraMissingError(f"{INSTALL_HINT} ({e})") from None
    return get_typestore(Stores.ROS2_HUMBLE)


def joint_state_schema() -> tuple[str, bytes]:
    """(schema name, ``ros2msg`` text with its dependencies) for ``sensor_msgs/msg/JointState``."""
    text, _md5 = _typestore().generate_msgdef(JOINT_STATE, ros_version=2)
    return JOINT_STATE, text.encode("utf-8")


def type_hash(ros_type: str = JOINT_STATE) -> str:
    """The message's RIHS01 type hash (REP 2011), as ROS 2 since Iron puts it on the wire: rmw_zenoh keys."""
    return str(_typestore().hash_rihs01(ros_type))


def encode_joint_state(t: float, names: Sequence[str], positions: Sequence[float], frame_id: str = "") -> bytes:
    """One JointState (stamp ``t`` seconds, ``positions`` in radians) as CDR bytes."""
    if len(names) != len(positions):
        raise ValueError(f"{len(names)} joint names for {len(positions)} positions")
    store = _typestore()
    types = store.types
    sec = math.floor(t)
    stamp = types["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=min(round((t - sec) * 1e9), 999_999_999))
    header = types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
    import numpy as np

    msg = types[JOINT_STATE](
        header=header,
        name=list(names),
        position=np.asarray(positions, dtype=np.float64),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    return bytes(store.serialize_cdr(msg, JOINT_STATE))
