"""The loop never waits for the view: a stalled or dead view costs the servos nothing.

Compared by outputs and counts, never by time: the same bytes reach the link, the same frames are processed,
and the loop makes exactly one non-blocking write per frame whatever the view does.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from telearm.cli.live import DEMO_RECORDING
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.pipeline import run_live
from telearm.sources import load_recording
from telearm.view.frame import ViewLayout
from telearm.view.handoff import FrameReceiver, FrameSender
from telearm.view.live import LiveView, ViewTap, layout_for

ROOT = Path(__file__).resolve().parents[2]
TELEBOT = ROOT / "robots" / "telebot.toml"


def _layout() -> ViewLayout:
    return ViewLayout("canonical", ("a", "b"), (1, 2), str(TELEBOT))


def test_a_full_pipe_drops_frames_at_once_and_a_reader_gets_whole_ones():
    layout = _layout()
    r, w = os.pipe()
    tx = FrameSender(w, layout)
    record = np.arange(layout.size, dtype=np.float64).tobytes()
    n = 2000  # far more than the pipe holds: nobody reads while they are sent
    results = [tx.send(record) for _ in range(n)]
    assert tx.counts.sent + tx.counts.dropped == n
    assert tx.counts.dropped > 0 and results.count(False) == tx.counts.dropped
    rx = FrameReceiver(r, layout)
    got = []
    while len(got) < tx.counts.sent:
        got += rx.drain()
    assert len(got) == tx.counts.sent  # every frame the pipe took arrives whole
    assert all(f.t == 0.0 and f.servo.tolist() == [float(layout.size - 4), float(layout.size - 3)] for f in got)
    tx.close()
    assert rx.drain() == [] and rx.eof


def test_a_closed_view_is_counted_not_raised():
    layout = _layout()
    r, w = os.pipe()
    tx = FrameSender(w, layout)
    os.close(r)
    record = bytes(layout.nbytes)
    assert not tx.send(record) and not tx.send(record)
    assert tx.counts.closed and tx.counts.dropped == 2 and tx.counts.sent == 0


def test_a_frame_too_big_for_one_atomic_write_is_refused_at_start():
    r, w = os.pipe()
    try:
        with pytest.raises(ValueError, match="more than one atomic pipe write"):
            FrameSender(w, ViewLayout("canonical", tuple(f"c{k}" for k in range(400)), (1,), ""))
    finally:
        os.close(r)
        os.close(w)


class _Sink:
    def __init__(self) -> None:
        self.lines: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.lines.append(data)


def _run(view: LiveView | None) -> tuple[list[bytes], list, int]:
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT)))
    seq = load_recording(str(DEMO_RECORDING), None)
    tap = ViewTap(view)
    results = []

    def on_frame(r, _s):
        results.append(r)
        tap.on_frame(r)

    sink = _Sink()
    summary = run_live(pipe, tap.frames(iter(seq)), sink, on_frame)
    return sink.lines, results, summary.frames


def test_a_stalled_or_dead_view_changes_nothing_the_servos_get():
    pytest.importorskip("viser", reason="the view extra (viser) is not installed")
    plain_lines, plain, n = _run(None)
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT)))
    layout = layout_for(pipe.vectorizer.channels, tuple(pipe.map.ids), str(TELEBOT))

    with LiveView(layout) as stalled:
        os.kill(stalled.process.pid, signal.SIGSTOP)  # the view process stops reading altogether
        try:
            stalled_lines, stalled_results, n_stalled = _run(stalled)
        finally:
            os.kill(stalled.process.pid, signal.SIGCONT)
        stalled_counts = stalled.counts
        assert stalled_counts.dropped > 0  # the view fell behind ...

    with LiveView(layout) as dead:
        dead.process.kill()  # the view is gone before the run starts
        dead.process.wait()
        dead_lines, dead_results, n_dead = _run(dead)
        dead_counts = dead.counts

    # ... and the servos got exactly what they get without a view
    assert stalled_lines == plain_lines and dead_lines == plain_lines
    assert n_stalled == n_dead == n == len(plain)
    for a, b, c in zip(plain, stalled_results, dead_results, strict=True):
        assert a.data == b.data == c.data and a.states == b.states == c.states
        np.testing.assert_array_equal(a.servo, b.servo)
        np.testing.assert_array_equal(a.servo, c.servo)
    # one hand-off attempt per frame, never a retry or a wait
    assert stalled_counts.sent + stalled_counts.dropped == n
    assert dead_counts.sent == 0 and dead_counts.dropped == n and dead_counts.closed
