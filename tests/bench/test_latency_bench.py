"""bench/latency.py's measuring helpers on real motion and the real firmware, and the section it writes."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.sources import load_recording

_PATH = Path(__file__).resolve().parents[2] / "bench" / "latency.py"
_spec = importlib.util.spec_from_file_location("bench_latency", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_latency"] = bench
_spec.loader.exec_module(bench)


@pytest.fixture(scope="module")
def keraal() -> tuple[list, np.ndarray]:
    """The bundled KERAAL recording's skeletons and what the default pipeline sends for them."""
    frames = list(load_recording(bench.RECORDING))
    return frames, bench._offline(frames, "none")


@pytest.mark.parametrize("delay", [0, 2, 5])
def test_output_lag_finds_a_known_delay_of_recorded_motion(keraal: tuple[list, np.ndarray], delay: int) -> None:
    _, sent = keraal
    late = np.vstack([np.repeat(sent[:1], delay, axis=0), sent[: len(sent) - delay]])
    got = bench.output_lag(late, sent, 30.0)
    assert got["servos_measured"] >= 6
    assert got["lag_frames"] == pytest.approx(delay, abs=0.1)
    assert got["lag_ms"] == pytest.approx(1000.0 * delay / 30.0, abs=4.0)


def test_a_servo_that_does_not_move_has_no_lag(keraal: tuple[list, np.ndarray]) -> None:
    _, sent = keraal
    still = sent.copy()
    still[:, 0] = 90.0
    per = bench.output_lag(still, still, 30.0)["per_servo"]
    assert per[0]["range_deg"] == 0.0 and bench.output_lag(still, still, 30.0)["servos_measured"] == 7


def test_speed_zero_lines_carry_the_same_angles(keraal: tuple[list, np.ndarray]) -> None:
    frames, _ = keraal
    pipe = build_pipeline(PipelineSpec(robot=str(bench.ROBOT)))
    results = [pipe.process(sk) for sk in frames[:30]]
    lines = [r.data for r in results]
    zero = bench.speed_zero(lines, np.array([r.servo for r in results]), pipe)
    for a, b in zip(lines, zero, strict=True):
        assert bench._moves(a) == bench._moves(b)
        assert all(f.endswith(",0") for f in b.decode().strip().strip("<>").split("><"))
        assert any(not f.endswith(",0") for f in a.decode().strip().strip("<>").split("><"))


def test_model_difference_of_a_run_with_itself_is_zero(keraal: tuple[list, np.ndarray]) -> None:
    frames, _ = keraal
    d = bench.model_difference(frames[:40], frames[:40])
    assert d["joint_median_mm"] == 0.0 and d["servo_p95_deg"] == 0.0


def test_totals_add_terms_and_sample_per_frame_ones() -> None:
    got = bench._total([[1.0, 1.0, 1.0], 2.5, [float("nan"), 0.5]], np.random.default_rng(0))
    assert got == {"median": 4.0, "p99": 4.0}


def test_the_section_is_replaced_in_place(tmp_path: Path) -> None:
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n")
    bench.write_results(doc, "first", "python bench/latency.py --results docs/results.md", "here")
    bench.write_results(doc, "second", "python bench/latency.py --results docs/results.md", "here")
    text = doc.read_text()
    assert text.startswith("# Results\n\nbefore\n") and text.count(bench.BEGIN) == 1 and text.count(bench.END) == 1
    assert "second" in text and "first" not in text and "do not edit by hand" in text


def test_models_run_in_turn_do_not_disturb_each_other(shared_data: Path) -> None:
    """Two MediaPipe graphs stepped frame by frame in turn give what each gives alone: the same landmarks."""
    pytest.importorskip("mediapipe", reason="mediapipe is not installed: pip install 'telearm[mediapipe]'")
    video = shared_data / "video" / "dumbells.mp4"
    if not video.is_file():
        pytest.skip(f"{video} is absent")
    runs = bench.compare_models(video, {"a": {}, "b": {}, "raw": {"smooth": False}}, max_frames=8)
    (a, ta), (b, tb), (raw, _) = runs["a"], runs["b"], runs["raw"]
    assert len(a) == len(b) == len(raw) == len(ta) == len(tb) == 8
    np.testing.assert_array_equal(np.array([s.positions for s in a]), np.array([s.positions for s in b]))
    assert bench.model_difference(a, b)["joint_median_mm"] == 0.0
    assert bench.model_difference(a, raw)["joint_median_mm"] > 0.0


def test_jitter_is_the_shake_and_not_the_motion(keraal: tuple[list, np.ndarray]) -> None:
    _, sent = keraal
    t = np.arange(200, dtype=np.float64)[:, None]
    ramp = np.hstack([10.0 + 0.5 * t, 90.0 - 0.25 * t])
    assert bench.jitter(ramp) == {"median_deg": 0.0, "p95_deg": 0.0}
    shake = ramp + 0.5 * (-1.0) ** t  # +-0.5 degrees every other frame: |second difference| 2
    assert bench.jitter(shake)["median_deg"] == pytest.approx(2.0)
    # on recorded motion the default filter shakes less than no filter
    filtered = bench._offline(keraal[0], bench.DEFAULT_FILTER)
    assert bench.jitter(filtered)["median_deg"] < bench.jitter(sent)["median_deg"]


def test_the_low_latency_column_runs_what_the_command_line_runs() -> None:
    from telearm.cli.options import LOW_LATENCY_FILTER_PARAMS

    spec = bench.low_latency_spec()
    assert spec.params == LOW_LATENCY_FILTER_PARAMS and not spec.ramp and spec.robot == str(bench.ROBOT)


def test_what_remains_is_the_nonzero_terms_largest_first() -> None:
    rows = [
        {"term": "pose model (MediaPipe full)", "low": [30.0, 40.0, 50.0]},
        {"term": "ramp (robot speed vs speed 0)", "low": 0.0},
        {"term": "wire (1 Mbaud)", "low": [0.8, 0.9, float("nan")]},
        {"term": "filter lag", "low": 7.5},
        {"term": "only the file path", "low": None},
    ]
    got = bench.remaining(rows, "low")
    assert got == [("pose model", 40.0), ("filter lag", 7.5), ("wire", pytest.approx(0.85))]
