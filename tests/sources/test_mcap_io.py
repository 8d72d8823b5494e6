"""MCAP sessions: write then read gives back identical frames and timing, and every channel."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from telearm.formats import read_skeletons
from telearm.servo_command import ServoCommand
from telearm.skeleton import BLAZEPOSE, SkeletonSequence
from telearm.sources.mcap_io import TOPICS, SessionWriter, read_session, write_sequence

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"


def _same(a: SkeletonSequence, b: SkeletonSequence) -> None:
    assert a.joint_set == b.joint_set
    np.testing.assert_array_equal(a.timestamps, b.timestamps)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.confidence, b.confidence)


def test_real_recording_round_trip_is_identical(tmp_path: Path) -> None:
    seq = read_skeletons(RECORDING)
    out = tmp_path / "s.mcap"
    write_sequence(seq, out)
    back = read_session(out)
    _same(seq, back.skeletons)
    assert back.raw is None and back.commands == []
    assert back.skeletons.source == seq.source


def test_missing_values_and_other_joint_sets_survive(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(5, len(BLAZEPOSE), 3))
    pos[1, 4] = np.nan
    pos[2, 7, 1] = np.inf  # any non-finite value is stored as missing
    conf = rng.uniform(size=(5, len(BLAZEPOSE)))
    seq = SkeletonSequence(np.array([0.1, 0.2, 0.30000000000000004, 1e6, 1e6 + 1 / 3]), pos, conf, BLAZEPOSE)
    write_sequence(seq, tmp_path / "b.mcap")
    back = read_session(tmp_path / "b.mcap").skeletons
    expect = pos.copy()
    expect[2, 7, 1] = np.nan
    np.testing.assert_array_equal(back.positions, expect)
    np.testing.assert_array_equal(back.timestamps, seq.timestamps)
    np.testing.assert_array_equal(back.confidence, conf)
    assert back.joint_set is BLAZEPOSE


def test_all_four_channels_with_json_schemas_and_ns_log_times(tmp_path: Path) -> None:
    seq = read_skeletons(RECORDING).slice(0, 10)
    channels = ("right.alpha", "right.beta")
    out = tmp_path / "full.mcap"
    with SessionWriter(out, {"robot": "telebot"}) as w:
        for k, sk in enumerate(seq):
            w.write_skeleton(sk)
            vals = np.array([k * 1.5, np.nan])
            w.write_angles(sk.timestamp, vals, np.array([1.0, 0.0]), channels)
            w.write_angles(sk.timestamp, vals + 1, np.array([1.0, 0.0]), channels, filtered=True)
            cmd = ServoCommand(1, 90.0 + k, 1500.0 + k, 120.0)
            w.write_commands(sk.timestamp, [cmd], ("tracking", "idle"), f"#1 P{1500 + k}\n".encode())
    s = read_session(out)
    _same(seq, s.skeletons)
    assert s.raw is not None and s.filtered is not None
    assert s.raw.channels == channels
    np.testing.assert_array_equal(s.raw.values[:, 0], np.arange(10) * 1.5)
    assert np.all(np.isnan(s.raw.values[:, 1]))
    np.testing.assert_array_equal(s.filtered.values[:, 0], np.arange(10) * 1.5 + 1)
    np.testing.assert_array_equal(s.raw.timestamps, seq.timestamps)
    assert [c.commands[0].pulse_us for c in s.commands] == [1500.0 + k for k in range(10)]
    assert s.commands[3].line == b"#1 P1503\n" and s.commands[3].states == ("tracking", "idle")
    assert s.metadata["robot"] == "telebot"
    # What Foxglove sees: json messages, jsonschema schemas, log times in ns from the frame times.
    with open(out, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert set(topics) == set(TOPICS)
        for ch in topics.values():
            assert ch.message_encoding == "json"
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        times = [m.log_time for _, ch, m in reader.iter_messages(topics=["/skeleton"])]
    assert times == [round(t * 1e9) for t in seq.timestamps]


def test_not_a_session_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "empty.mcap"
    with SessionWriter(p):
        pass
    with pytest.raises(ValueError, match="no messages on /skeleton"):
        read_session(p)
