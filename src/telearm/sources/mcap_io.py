"""Session recordings in MCAP: skeletons, raw and filtered angles, servo commands, with JSON schemas.

A session file holds what a live run saw and did, on four channels, JSON-encoded with ``jsonschema``
schemas so Foxglove (and any MCAP tool) opens them without our code:

* ``/skeleton``          the input frames (joint set in the channel metadata and every message);
* ``/angles/raw``        the vectorizer's angles and their confidence;
* ``/angles/filtered``   the filter's output (with the raw frame's confidence, which is what gates servos);
* ``/servo/commands``    the commands sent, each servo's safety state and the exact bytes on the wire;
* ``/joint_states``      (optional) the robot's joints as ROS 2 ``sensor_msgs/msg/JointState`` in CDR with its
  ``ros2msg`` schema, for ROS 2 tools (``ros2 bag play``, Foxglove's ROS panels).

Log and publish times are nanoseconds from the frame timestamps (seconds); the message also carries ``t``
as a JSON float (``repr`` precision), so a read-back recording has bit-identical timestamps and positions.
Missing values (NaN) are JSON ``null``.

This lives in ``sources/`` rather than ``formats/`` because it is a session log of the whole pipeline
(angles and servo commands, not only skeletons); ``read_session(...).skeletons`` is the plain reader.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from telearm.angles import AngleSequence
from telearm.servo_command import ServoCommand
from telearm.skeleton import JOINT_SETS, JointSet, Skeleton, SkeletonSequence

SKELETON, RAW, FILTERED, COMMANDS = "/skeleton", "/angles/raw", "/angles/filtered", "/servo/commands"
TOPICS = (SKELETON, RAW, FILTERED, COMMANDS)
#: The robot's joint angles as ROS 2 ``sensor_msgs/msg/JointState`` (CDR), when the session has a robot model.
JOINT_STATES = "/joint_states"
PROFILE = "telearm.session.v1"

_NUM = {"type": ["number", "null"]}
_SCHEMAS: dict[str, dict[str, Any]] = {
    SKELETON: {
        "title": "telearm.Skeleton",
        "description": "One frame: metres, Kinect convention (x horizontal, y up, z away from the sensor).",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "capture time, seconds"},
            "joint_set": {"type": "string"},
            "joints": {
                "type": "object",
                "description": "joint name (the joint set's own) to position and confidence; null = missing",
                "additionalProperties": {
                    "type": "object",
                    "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "confidence": {"type": "number"}},
                    "required": ["x", "y", "z", "confidence"],
                },
            },
        },
        "required": ["t", "joint_set", "joints"],
    },
    RAW: {
        "title": "telearm.Angles",
        "type": "object",
        "properties": {
            "t": {"type": "number"},
            "channels": {"type": "array", "items": {"type": "string"}},
            "values": {"type": "array", "items": _NUM, "description": "degrees; null = no angle"},
            "confidence": {"type": "array", "items": {"type": "number"}},
        },
        "required": ["t", "channels", "values", "confidence"],
    },
    COMMANDS: {
        "title": "telearm.ServoCommands",
        "type": "object",
        "properties": {
            "t": {"type": "number"},
            "commands": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "id": {"type": "integer"},
                        "angle": {"type": "number", "description": "servo degrees"},
                        "pulse_us": {"type": "number"},
                        "speed": {"type": "number", "description": "degrees per second"},
                    },
                    "required": ["id", "angle", "pulse_us", "speed"],
                },
            },
            "states": {"type": "array", "items": {"type": "string"}},
            "line": {
                "type": "string",
                "description": "the exact bytes written to the link: ASCII text for line protocols, hexadecimal "
                "digits for binary ones (see line_encoding)",
            },
            "line_encoding": {"type": "string", "enum": ["ascii", "hex"]},
        },
        "required": ["t", "commands", "states", "line"],
    },
}
_SCHEMAS[FILTERED] = dict(_SCHEMAS[RAW], title="telearm.FilteredAngles")


def _f(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _nan(v: float | None) -> float:
    return np.nan if v is None else float(v)


def _ns(t: float) -> int:
    return max(0, round(t * 1e9))


def _line(data: bytes) -> dict[str, str]:
    """The bytes on the wire as readable text where they are (our ASCII protocol, SSC-32), else as hex
    (Maestro, Dynamixel), so a session keeps them exactly either way."""
    if all(32 <= b < 127 or b in b"\r\n" for b in data):
        return {"line": data.decode("ascii"), "line_encoding": "ascii"}
    return {"line": data.hex(), "line_encoding": "hex"}


def _dumps(msg: dict[str, Any]) -> bytes:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode("utf-8")


class SessionWriter:
    """Write a session MCAP; use as a context manager so the file is finalized even on Ctrl-C."""

    def __init__(self, out: str | Path | IO[bytes], metadata: dict[str, str] | None = None) -> None:
        self._own = not hasattr(out, "write")
        self._fh: IO[bytes] = open(out, "wb") if self._own else out  # type: ignore[arg-type, assignment]  # noqa: SIM115
        self._w = Writer(self._fh, compression=CompressionType.NONE)
        self._w.start(profile=PROFILE, library="telearm")
        if metadata:
            self._w.add_metadata("telearm", {k: str(v) for k, v in metadata.items()})
        self._schema = {
            topic: self._w.register_schema(s["title"], "jsonschema", json.dumps(s).encode())
            for topic, s in _SCHEMAS.items()
        }
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = dict.fromkeys(TOPICS, 0)
        self._joint_set: JointSet | None = None
        self.closed = False

    def _channel(self, topic: str, meta: dict[str, str] | None = None) -> int:
        if topic not in self._channels:
            self._channels[topic] = self._w.register_channel(topic, "json", self._schema[topic], meta or {})
        return self._channels[topic]

    def _add(self, topic: str, t: float, msg: dict[str, Any], meta: dict[str, str] | None = None) -> None:
        ch = self._channel(topic, meta)
        self._seq[topic] += 1
        self._w.add_message(ch, _ns(t), _dumps(msg), _ns(t), self._seq[topic])

    def write_skeleton(self, sk: Skeleton) -> None:
        js = sk.joint_set
        if self._joint_set is None:
            self._joint_set = js
        elif js != self._joint_set:
            raise ValueError(f"a session holds one joint set: {self._joint_set.name}, not {js.name}")
        joints = {
            name: {
                "x": _f(sk.positions[i, 0]),
                "y": _f(sk.positions[i, 1]),
                "z": _f(sk.positions[i, 2]),
                "confidence": float(sk.confidence[i]),
            }
            for i, name in enumerate(js.names)
        }
        msg = {"t": float(sk.timestamp), "joint_set": js.name, "joints": joints}
        self._add(SKELETON, sk.timestamp, msg, {"joint_set": js.name, "joints": ",".join(js.names)})

    def write_angles(
        self, t: float, values: np.ndarray, confidence: np.ndarray, channels: Sequence[str], filtered: bool = False
    ) -> None:
        msg = {
            "t": float(t),
            "channels": list(channels),
            "values": [_f(v) for v in values],
            "confidence": [float(c) for c in confidence],
        }
        self._add(FILTERED if filtered else RAW, t, msg)

    def write_commands(
        self, t: float, commands: Sequence[ServoCommand], states: Sequence[str] = (), line: bytes = b""
    ) -> None:
        msg = {
            "t": float(t),
            "commands": [
                {
                    "id": int(c.servo_id),
                    "angle": float(c.angle),
                    "pulse_us": float(c.pulse_us),
                    "speed": float(c.speed),
                }
                for c in commands
            ],
            "states": list(states),
            **_line(line),
        }
        self._add(COMMANDS, t, msg)

    def write_joint_state(self, t: float, names: Sequence[str], positions_rad: Sequence[float]) -> None:
        """The robot's joints as ROS 2 ``sensor_msgs/msg/JointState`` on ``/joint_states`` (CDR), so
        ``ros2 bag`` and Foxglove's ROS views read it; needs the ``[ros2]`` extra."""
        from telearm.sources.ros2_messages import encode_joint_state, joint_state_schema

        if JOINT_STATES not in self._channels:
            name, text = joint_state_schema()
            schema = self._w.register_schema(name, "ros2msg", text)
            self._channels[JOINT_STATES] = self._w.register_channel(JOINT_STATES, "cdr", schema, {})
            self._seq[JOINT_STATES] = 0
        self._seq[JOINT_STATES] += 1
        data = encode_joint_state(t, names, positions_rad)
        self._w.add_message(self._channels[JOINT_STATES], _ns(t), data, _ns(t), self._seq[JOINT_STATES])

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._w.finish()  # type: ignore[no-untyped-call]  # mcap's Writer.finish has no annotations
        if self._own:
            self._fh.close()
        else:
            self._fh.flush()

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_sequence(seq: SkeletonSequence, out: str | Path, metadata: dict[str, str] | None = None) -> None:
    """A whole recording to an MCAP with only the ``/skeleton`` channel (``telearm convert``)."""
    meta = {"source": seq.source} | (metadata or {})
    with SessionWriter(out, meta) as w:
        for sk in seq:
            w.write_skeleton(sk)


@dataclass(frozen=True)
class CommandFrame:
    """One ``/servo/commands`` message read back."""

    timestamp: float
    commands: tuple[ServoCommand, ...]
    states: tuple[str, ...]
    line: bytes


@dataclass
class Session:
    """A session file read back: the skeletons, and whichever other channels it holds (None if absent)."""

    skeletons: SkeletonSequence
    raw: AngleSequence | None = None
    filtered: AngleSequence | None = None
    commands: list[CommandFrame] = field(default_factory=list)
    metadata: dict[str, str] = field(default_factory=dict)


def _angles(msgs: list[dict[str, Any]], path: str, topic: str) -> AngleSequence | None:
    if not msgs:
        return None
    channels = tuple(msgs[0]["channels"])
    for k, m in enumerate(msgs):
        if tuple(m["channels"]) != channels:
            raise ValueError(f"{path}: {topic} message {k}: channels changed mid-session")
    return AngleSequence(
        np.array([m["t"] for m in msgs], dtype=np.float64),
        np.array([[_nan(v) for v in m["values"]] for m in msgs], dtype=np.float64).reshape(len(msgs), -1),
        np.array([m["confidence"] for m in msgs], dtype=np.float64).reshape(len(msgs), -1),
        channels,
    )


def read_session(path: str | Path) -> Session:
    """Read a session MCAP back; raises ValueError naming the file and message on anything unexpected."""
    by_topic: dict[str, list[dict[str, Any]]] = {t: [] for t in TOPICS}
    metadata: dict[str, str] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        try:
            for _schema, channel, message in reader.iter_messages(topics=list(TOPICS), log_time_order=False):
                if channel.message_encoding != "json":
                    raise ValueError(f"{path}: channel {channel.topic} is {channel.message_encoding}, not json")
                by_topic[channel.topic].append(json.loads(message.data))
            for rec in reader.iter_metadata():
                if rec.name == "telearm":
                    metadata.update(rec.metadata)
        except (json.JSONDecodeError, KeyError) as e:
            raise ValueError(f"{path}: not a telearm session MCAP ({e})") from None
    sk = by_topic[SKELETON]
    if not sk:
        raise ValueError(f"{path}: no messages on {SKELETON}")
    name = sk[0]["joint_set"]
    if name not in JOINT_SETS:
        raise ValueError(f"{path}: {SKELETON} message 0: unknown joint set {name!r}")
    js = JOINT_SETS[name]
    pos = np.full((len(sk), len(js), 3), np.nan)
    conf = np.zeros((len(sk), len(js)))
    for k, m in enumerate(sk):
        if m["joint_set"] != name:
            raise ValueError(f"{path}: {SKELETON} message {k}: joint set changed to {m['joint_set']!r}")
        for i, joint in enumerate(js.names):
            j = m["joints"].get(joint)
            if j is None:
                continue
            pos[k, i] = (_nan(j["x"]), _nan(j["y"]), _nan(j["z"]))
            conf[k, i] = float(j["confidence"])
    seq = SkeletonSequence(
        np.array([m["t"] for m in sk], dtype=np.float64), pos, conf, js, metadata.get("source", str(path))
    )
    commands = [
        CommandFrame(
            float(m["t"]),
            tuple(ServoCommand(int(c["id"]), float(c["angle"]), float(c["pulse_us"]), float(c["speed"]))
                  for c in m["commands"]),
            tuple(m["states"]),
            bytes.fromhex(m["line"]) if m.get("line_encoding") == "hex" else m["line"].encode("ascii"),
        )
        for m in by_topic[COMMANDS]
    ]  # fmt: skip
    return Session(
        seq, _angles(by_topic[RAW], str(path), RAW), _angles(by_topic[FILTERED], str(path), FILTERED), commands,
        metadata,
    )  # fmt: skip


def read_mcap_skeletons(path: str | Path) -> SkeletonSequence:
    """The ``/skeleton`` channel of a session MCAP, as every other reader returns it."""
    return read_session(path).skeletons
