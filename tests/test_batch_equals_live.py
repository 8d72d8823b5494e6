"""The vectorised batch (``Pipeline.run_chunks``: the VA over a chunk, the filter's float path, the safety rules
and the ASCII lines as array operations) sends what the live loop (``Pipeline.process``, frame by frame) sends:
the same bytes, servo targets, states, filtered values and counters, to the bit, on real recorded motion and on
hostile input (NaN and zero joints, unconfident runs long enough to rest, a jittered clock), with chunk
borders anywhere (inside a hold, inside a rest)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.cli import DEMO_RECORDING
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.filters import make_filter
from telearm.formats import read_skeletons
from telearm.pipeline import RESTING, Pipeline
from telearm.servo import parse_robot
from telearm.skeleton import SkeletonSequence
from telearm.vectorize import PaperVectorizer

ROOT = Path(__file__).resolve().parents[1]
ROBOT = str(ROOT / "robots" / "telebot.toml")

SPECS = {
    "default": PipelineSpec(robot=ROBOT),  # kinematic retargeter, its gate, the telearm filter on directions
    "paper": PipelineSpec(robot=ROBOT, retarget="paper"),  # the paper's VA, the telearm filter on its angles
    "paper-lkf": PipelineSpec(robot=ROBOT, retarget="paper", filter="paper-lkf"),
}


def _hostile(seq: SkeletonSequence, seed: int) -> SkeletonSequence:
    """The recording with joints lost (NaN, the all-zero marker, confidence 0 or 0.5), a second of lost
    tracking on every joint (servos hold, then rest), another on one arm, and timestamps jittered."""
    rng = np.random.default_rng(seed)
    pos, conf = seq.positions.copy(), seq.confidence.copy()
    t, j = conf.shape
    pos[rng.random((t, j)) < 0.03] = np.nan
    pos[rng.random((t, j)) < 0.03] = 0.0
    conf[rng.random((t, j)) < 0.05] = 0.0
    conf[rng.random((t, j)) < 0.1] = 0.5
    conf[60:100] = 0.0  # everything lost for over a second (rest_after_s is 1 s)
    for name in ("ElbowLeft", "WristLeft"):
        conf[130:175, seq.joint_set.index(name)] = 0.0
    pos[120, :, :] = 1e300  # a skeleton thrown across the room
    step = np.diff(seq.timestamps)
    times = seq.timestamps[0] + np.concatenate([[0.0], np.cumsum(step * rng.uniform(0.7, 1.3, len(step)))])
    return SkeletonSequence(np.round(times, 6), pos, conf, seq.joint_set, seq.source)


def _assert_batch_is_live(pipe_live: Pipeline, pipe_batch: Pipeline, seq: SkeletonSequence, chunk: int) -> None:
    live = [pipe_live.process(sk) for sk in seq]
    parts = list(pipe_batch.run_chunks(seq.slice(k, k + chunk) for k in range(0, len(seq), chunk)))
    assert [d for p in parts for d in p.data] == [f.data for f in live]
    assert [s for p in parts for s in p.states] == [f.states for f in live]
    servo = np.concatenate([p.servo for p in parts])
    np.testing.assert_array_equal(servo.view(np.uint64), np.array([f.servo for f in live]).view(np.uint64))
    filtered = np.concatenate([p.filtered.values for p in parts])
    np.testing.assert_array_equal(filtered, np.array([f.filtered for f in live]))
    raw = np.concatenate([p.raw.values for p in parts])
    np.testing.assert_array_equal(raw, np.array([f.raw.values for f in live]))
    assert pipe_batch.safety.counters == pipe_live.safety.counters


@pytest.mark.parametrize("spec", SPECS.values(), ids=SPECS.keys())
@pytest.mark.parametrize("damage", [None, 1, 2], ids=["as-recorded", "hostile-1", "hostile-2"])
def test_batch_sends_what_live_sends_on_the_bundled_recording(spec: PipelineSpec, damage: int | None) -> None:
    seq = read_skeletons(DEMO_RECORDING)
    if damage is not None:
        seq = _hostile(seq, damage)
    live, batch = build_pipeline(spec), build_pipeline(spec)
    _assert_batch_is_live(live, batch, seq, chunk=37 if damage != 2 else 23)
    if damage is not None:
        assert batch.safety.counters.held > 0 and batch.safety.counters.rested > 0


def test_batch_sends_what_live_sends_with_checksums_and_rest_across_chunk_borders() -> None:
    """A robot whose lines carry checksums, losing every joint for long stretches cut by chunk borders."""
    import tomllib

    data = tomllib.loads(Path(ROBOT).read_text())
    data["robot"]["checksum"] = True
    data.setdefault("safety", {})["rest_after_s"] = 0.2
    robot = parse_robot(data, "telebot-checksum")
    seq = _hostile(read_skeletons(DEMO_RECORDING), 3)
    def make() -> Pipeline:
        return Pipeline(PaperVectorizer(), make_filter("telearm"), robot)

    live, batch = make(), make()
    _assert_batch_is_live(live, batch, seq, chunk=11)
    parts = list(make().run_chunks([seq]))
    assert any(RESTING in s for s in parts[0].states) and any(b"*" in d for d in parts[0].data)


@pytest.mark.parametrize("protocol", ["maestro", "ssc32"])
def test_a_protocol_without_a_table_encoder_is_encoded_frame_by_frame(protocol: str) -> None:
    """Protocols without ``encode_table`` (the Maestro keeps state: it sends a speed only when it changes)
    get commands and ``encode`` frame by frame in the batch too, across chunk borders."""
    import tomllib

    data = tomllib.loads(Path(ROBOT).read_text())
    data["robot"]["protocol"] = protocol
    data["safety"]["rest_after_s"] = 0.3
    robot = parse_robot(data, f"telebot-{protocol}")

    def make() -> Pipeline:
        return Pipeline(PaperVectorizer(), make_filter("telearm"), robot)

    live, batch = make(), make()
    assert not hasattr(batch.protocol, "encode_table")
    _assert_batch_is_live(live, batch, _hostile(read_skeletons(DEMO_RECORDING), 4), chunk=29)


SHARED = [
    "kinect_v1/msr_action3d/a01_s01_e01_skeleton3D.txt",
    "kinect_v1/msr_action3d/a13_s01_e03_skeleton3D.txt",
    "kinect_v1/msrc12/P1_1_1_p06.csv",
    "kinect_v2/krajjat_sequence_ainhoa_trimmed.tsv",
]


@pytest.mark.parametrize("name", SHARED)
@pytest.mark.parametrize("spec", [SPECS["default"], SPECS["paper"]], ids=["default", "paper"])
def test_batch_sends_what_live_sends_on_other_sensors(shared_data: Path, name: str, spec: PipelineSpec) -> None:
    path = shared_data / name
    if not path.exists():
        pytest.skip(f"{path} is absent")
    seq = read_skeletons(path)
    _assert_batch_is_live(build_pipeline(spec), build_pipeline(spec), seq, chunk=64)
