"""The wire messages: round trips, every refusal reason, and agreement with the JSON Schema files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from telearm.net.messages import (
    MAX_MESSAGE,
    ArmFrame,
    MessageError,
    RobotState,
    decode_arm,
    decode_state,
    encode_arm,
    encode_state,
    new_id,
)

jsonschema = pytest.importorskip("jsonschema", reason="the dev extra brings jsonschema for the schema files")

SCHEMA_DIR = Path(__file__).resolve().parents[2] / "src" / "telearm" / "net" / "schema"
CHANNELS = ("right.alpha", "right.beta", "left.alpha")


def _frame(**kw: Any) -> ArmFrame:
    base: dict[str, Any] = dict(
        session=new_id(), robot=new_id(), seq=7, sent_ns=1_700_000_000_123_456_789, t=12.5, channels=CHANNELS,
        values=np.array([10.0, np.nan, 170.25]), confidence=np.array([1.0, 0.0, 0.5]),
    )  # fmt: skip
    return ArmFrame(**(base | kw))


def _arm_dict(**changes: Any) -> dict[str, Any]:
    msg: dict[str, Any] = json.loads(encode_arm(_frame()))
    msg.update(changes)
    return msg


def _dumps(msg: dict[str, Any]) -> str:
    return json.dumps(msg, separators=(",", ":"))


def _validator(name: str) -> Any:
    schema = json.loads((SCHEMA_DIR / name).read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_arm_frame_round_trip_keeps_every_field() -> None:
    f = _frame()
    g = decode_arm(encode_arm(f))
    assert (g.session, g.robot, g.seq, g.sent_ns, g.t, g.channels) == (
        f.session, f.robot, f.seq, f.sent_ns, f.t, f.channels,
    )  # fmt: skip
    np.testing.assert_array_equal(g.values, f.values)  # NaN travels as null and comes back NaN
    np.testing.assert_array_equal(g.confidence, f.confidence)


def test_robot_state_round_trip() -> None:
    s = RobotState(
        robot=new_id(), seq=3, sent_ns=5, session=new_id(), mode="holding", echo_seq=9, echo_sent_ns=4,
        held_ns=1000, one_way_ms=0.25, servo_ids=(1, 2), targets=(90.0, float("nan")),
        servo_states=("holding", "idle"), dropped={"stale": 2}, link="ok", replies={"OK": 5}, link_drops=1,
    )  # fmt: skip
    t = decode_state(encode_state(s))
    assert t.targets[0] == 90.0 and np.isnan(t.targets[1])
    assert (t.mode, t.echo_seq, t.held_ns, t.dropped, t.replies, t.link_drops) == (
        "holding", 9, 1000, {"stale": 2}, {"OK": 5}, 1,
    )  # fmt: skip


def test_unknown_fields_are_ignored_so_later_versions_can_add_optional_ones() -> None:
    msg = _arm_dict(segments={"right.upper": [0.0, -1.0, 0.0]})
    assert decode_arm(json.dumps(msg).encode()).seq == 7


BAD_ARM: list[tuple[str, bytes]] = [
    ("oversized", b" " * (MAX_MESSAGE + 1)),
    ("bad_json", b"\xff\xfe"),
    ("bad_json", b'{"v":1,'),
    ("not_object", b"[1, 2]"),
    ("non_finite", _dumps(_arm_dict()).replace('"t":12.5', '"t":NaN').encode()),
    ("non_finite", _dumps(_arm_dict()).replace("170.25", "Infinity").encode()),
    ("duplicate_key", _dumps(_arm_dict()).replace('"seq":7', '"seq":7,"seq":99999').encode()),
    ("bad_version", _dumps(_arm_dict(v=2)).encode()),
    ("bad_version", _dumps(_arm_dict(v=True)).encode()),
    ("bad_kind", _dumps(_arm_dict(kind="robot-state")).encode()),
    ("bad_id", _dumps(_arm_dict(session="abc")).encode()),
    ("bad_id", _dumps(_arm_dict(robot="G" * 32)).encode()),
    ("bad_value", _dumps(_arm_dict(seq=-1)).encode()),
    ("bad_value", _dumps(_arm_dict(seq=True)).encode()),
    ("bad_value", _dumps(_arm_dict(seq=2**60)).encode()),
    ("bad_value", _dumps(_arm_dict(t=1e300)).encode()),
    ("bad_value", _dumps(_arm_dict(t="12")).encode()),
    ("bad_value", _dumps(_arm_dict(values=[1e300, None, 1.0])).encode()),
    ("bad_value", _dumps(_arm_dict(confidence=[1.5, 0.0, 0.0])).encode()),
    ("bad_value", _dumps(_arm_dict(confidence=[-0.5, 0.0, 0.0])).encode()),
    ("bad_shape", _dumps(_arm_dict(values=[1.0, 2.0])).encode()),
    ("bad_shape", _dumps(_arm_dict(confidence="1")).encode()),
    ("bad_shape", _dumps(_arm_dict(channels=[f"c{i}" for i in range(65)])).encode()),
    ("bad_channels", _dumps(_arm_dict(channels=["right.alpha", "right.alpha", "x"])).encode()),
    ("bad_channels", _dumps(_arm_dict(channels=["right alpha", "b", "c"])).encode()),
    ("bad_channels", _dumps(_arm_dict(channels=[], values=[], confidence=[])).encode()),
]


@pytest.mark.parametrize(("reason", "data"), BAD_ARM, ids=[f"{r}-{i}" for i, (r, _) in enumerate(BAD_ARM)])
def test_bad_arm_frames_are_refused_with_their_reason(reason: str, data: bytes) -> None:
    with pytest.raises(MessageError) as e:
        decode_arm(data)
    assert e.value.reason == reason


def test_what_the_encoder_writes_validates_against_the_schema_files() -> None:
    _validator("arm-frame-v1.json").validate(json.loads(encode_arm(_frame())))
    _validator("arm-frame-v1.json").validate(json.loads(encode_arm(_frame(robot=""))))
    state = RobotState(
        robot=new_id(), seq=1, sent_ns=2, servo_ids=(1,), targets=(float("nan"),), servo_states=("idle",)
    )
    _validator("robot-state-v1.json").validate(json.loads(encode_state(state)))


#: Rules JSON Schema cannot state (array lengths that must match each other, duplicate keys, NaN literals,
#: byte limits) are the decoder's alone; every other refusal is in the schema file too.
NOT_IN_SCHEMA = {0, 1, 2, 4, 5, 6, 20}


@pytest.mark.parametrize("index", sorted(set(range(len(BAD_ARM))) - NOT_IN_SCHEMA))
def test_the_schema_refuses_what_the_decoder_refuses(index: int) -> None:
    assert not _validator("arm-frame-v1.json").is_valid(json.loads(BAD_ARM[index][1]))
