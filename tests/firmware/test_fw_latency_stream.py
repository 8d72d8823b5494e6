"""bench/latency.py's firmware term: real pipeline lines through the real firmware in simavr. Here, not in
tests/bench, because the firmware suite runs after the firmware image is built (`make -C firmware test`)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.links import avr
from telearm.sources import load_recording

_BENCH = Path(__file__).resolve().parents[2] / "bench"
if str(_BENCH) not in sys.path:  # bench/latency.py imports its sibling modules (doc_sections, firmware)
    sys.path.insert(0, str(_BENCH))
_PATH = _BENCH / "latency.py"
_spec = importlib.util.spec_from_file_location("bench_latency", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_latency"] = bench
_spec.loader.exec_module(bench)


def test_the_firmware_stream_shows_every_line_and_its_pulses() -> None:
    """Twenty real lines at speed 0 through the firmware in simavr: each is applied, each changed servo pulses
    at its new width within a frame and a pulse train, and the pulses follow the commands without a ramp."""
    ok, why = avr.avr_available()
    if not ok:
        pytest.skip(why)
    frames = list(load_recording(bench.RECORDING))
    pipe = build_pipeline(PipelineSpec(robot=str(bench.ROBOT)))
    results = [pipe.process(sk) for sk in frames[60:80]]
    lines = bench.speed_zero([r.data for r in results], np.array([r.servo for r in results]), pipe)
    times = [r.timestamp for r in results]
    stream = bench.firmware_stream(lines, times, avr.DEFAULT_ELF, 115200)
    info = stream["lines"]
    assert [d["bytes"] for d in info] == [len(d) for d in lines if d]
    assert all(d["apply_cycles"] > 0 and d["parse_cycles"] > d["apply_cycles"] for d in info)
    assert all(b["first"] < a["first"] for a, b in zip(info[1:], info, strict=False))
    waits = bench.frame_wait(stream, lines)
    assert len(waits) >= 20
    assert all(0.0 <= w <= 20.0 + 8 * 2.5 for w in waits)  # the next frame, then the pulse train before it
    last = bench._moves([d for d in lines if d][-1])
    for sid, angle in last.items():
        width_us = stream["servo_pulses"][sid - 1][-1][1] / (avr.CPU_HZ / 1e6)
        assert width_us == pytest.approx(bench._us(angle), abs=1.0)
