"""The UDP source fed by the example sender over loopback, with malformed datagrams mixed in."""

from __future__ import annotations

import itertools
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from telearm.formats import read_skeletons
from telearm.skeleton import CANONICAL, Skeleton, SkeletonSequence, to_canonical
from telearm.sources.udp import (
    FrameError,
    SenderClock,
    UdpSource,
    decode_frame,
    encode_frame,
    is_loopback,
    parse_address,
    warn_if_exposed,
)

ROOT = Path(__file__).resolve().parents[2]
SENDER = ROOT / "examples" / "udp_sender.py"
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"

#: (datagram, the reason it must be counted under)
BAD: list[tuple[bytes, str]] = [
    (b"not json{", "bad_json"),
    (b"\xff\xfe\x00", "bad_json"),
    (b"[1, 2, 3]", "not_object"),
    (b'{"v": 2, "t": 1.0, "joints": {}}', "bad_version"),
    (b'{"t": 1.0, "joints": {}}', "bad_version"),
    (b'{"v": true, "t": 1.0, "joints": {}}', "bad_version"),
    (b'{"v": 1, "joints": {}}', "bad_time"),
    (b'{"v": 1, "t": "soon", "joints": {}}', "bad_value"),
    (b'{"v": 1, "t": 1.0}', "bad_joints"),
    (b'{"v": 1, "t": 1.0, "joints": {"Tail": [0, 0, 1]}}', "unknown_joint"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, 1]}}', "bad_value"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, 1, 2, 1.5]}}', "bad_value"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, null, 2]}}', "bad_value"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [NaN, 1, 2]}}', "non_finite"),
    (b'{"v": 1, "t": 1e400, "joints": {}}', "non_finite"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, -Infinity, 2]}}', "non_finite"),
    (b'{"v": 1, "pad": "' + b"x" * 9000 + b'"}', "oversized"),
    # issue 13: a time no clock reaches, duplicate keys (Python keeps the last, other parsers the first)
    (b'{"v": 1, "t": 1e300, "joints": {"Head": [0, 1, 2]}}', "bad_time"),
    (b'{"v": 1, "t": -1e11, "joints": {}}', "bad_time"),
    (b'{"v": 1, "t": ' + b"9" * 400 + b', "joints": {}}', "non_finite"),
    (b'{"v": 1, "t": 1.0, "t": 99999.0, "joints": {}}', "duplicate_key"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, 1, 2], "Head": [5, 5, 5]}}', "duplicate_key"),
    (b'{"v": 1, "t": 1.0, "joints": {"Head": [0, 1e300, 2]}}', "bad_value"),
]
MAX_BYTES = 8192  # IPv4 cannot carry a > 64 KiB datagram, so the size limit is exercised with a lower one


@pytest.mark.parametrize(("data", "reason"), BAD)
def test_decode_rejects_by_reason(data: bytes, reason: str) -> None:
    with pytest.raises(FrameError) as e:
        decode_frame(data, MAX_BYTES)
    assert e.value.reason == reason


def test_encode_decode_is_exact_and_leaves_out_missing_joints() -> None:
    rng = np.random.default_rng(1)
    pos = rng.normal(size=(25, 3))
    conf = rng.choice([0.0, 0.5, 1.0], size=25)
    pos[3] = np.nan  # a missing joint is not sent and comes back missing
    sk = Skeleton(12.345678901234567, pos, conf, CANONICAL)
    data = encode_frame(sk)
    assert b"NaN" not in data and "Head" not in json.loads(data)["joints"]
    back = decode_frame(data)
    assert back.timestamp == sk.timestamp
    expect_conf = conf.copy()
    expect_conf[3] = 0.0
    np.testing.assert_array_equal(back.positions, pos)
    np.testing.assert_array_equal(back.confidence, expect_conf)


def test_parse_address() -> None:
    assert parse_address("udp://0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("127.0.0.1:5") == ("127.0.0.1", 5)
    assert parse_address("udp://:9000") == ("127.0.0.1", 9000)  # no host: this machine only
    assert parse_address("udp://[::1]:9000") == ("::1", 9000)
    for bad in ("udp://localhost", "udp://127.0.0.1:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)


def test_binds_loopback_by_default_and_warns_for_any_other_address(caplog: pytest.LogCaptureFixture) -> None:
    with UdpSource(port=0) as src:
        assert src.address[0] == "127.0.0.1" and not src.exposed
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.3.2.1", "::1", "localhost"))
    caplog.set_level("WARNING", logger="telearm.sources.udp")
    for host in ("127.0.0.1", "::1"):
        assert not warn_if_exposed(host)
    assert not caplog.records
    # checked without binding: the tests never listen beyond loopback
    for host in ("0.0.0.0", "::", "192.168.1.20", "robot.example"):
        assert warn_if_exposed(host)
    assert len(caplog.records) == 4 and "any machine" in caplog.records[0].getMessage()


def _send_bad(port: int, items: list[tuple[bytes, str]]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for data, _ in items:
            s.sendto(data, ("127.0.0.1", port))
            time.sleep(0.005)


def test_example_sender_over_loopback_with_malformed_datagrams_mixed_in() -> None:
    seq = read_skeletons(RECORDING)
    expected = to_canonical(seq)
    src = UdpSource("127.0.0.1", 0, timeout=0.05, max_bytes=MAX_BYTES, idle_frames=False)
    port = src.address[1]
    got: list[Skeleton] = []
    reader = threading.Thread(target=lambda: got.extend(src), daemon=True)
    reader.start()
    try:
        _send_bad(port, BAD[:6])  # before the first good frame
        noise = threading.Thread(target=_send_bad, args=(port, BAD[6:]))
        sender = subprocess.Popen(
            [sys.executable, str(SENDER), str(RECORDING), "--to", f"127.0.0.1:{port}", "--speed", "8"],
            stderr=subprocess.PIPE,
            text=True,
        )
        noise.start()  # while the sender streams
        _, err = sender.communicate(timeout=60)
        noise.join()
        assert sender.returncode == 0, err
        # Frames that go back in time (a duplicate, a late datagram) are dropped too.
        late = [(encode_frame(expected[i]), "out_of_order") for i in (0, len(seq) // 2)]
        _send_bad(port, late)
        deadline = time.monotonic() + 20
        while src.received < len(seq) + len(BAD) + len(late) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        src.stop()
        reader.join(timeout=5)
        src.close()
    assert not reader.is_alive()
    # A consumer that falls behind gets the newest frame, the older ones are "superseded": what arrives is
    # the recording in order, possibly with gaps, bit-exact, and every datagram is accounted for.
    assert src.accepted == len(got) and src.accepted + sum(src.dropped.values()) == src.received
    assert src.accepted >= len(seq) - src.dropped["superseded"]
    index = {_key(expected.positions[i]): i for i in range(len(seq))}
    picked = [index[_key(f.positions)] for f in got]
    assert all(b > a for a, b in itertools.pairwise(picked)) and picked[-1] == len(seq) - 1
    back = SkeletonSequence.from_frames(got)
    np.testing.assert_array_equal(back.positions, expected.positions[picked])
    np.testing.assert_array_equal(back.confidence, expected.confidence[picked])
    # Stamped on the receiver's clock: increasing, never ahead of it; the sender's t only ordered them.
    assert np.all(np.diff(back.timestamps) > 0) and back.timestamps[-1] <= time.monotonic()
    assert src.sender_time == expected.timestamps[-1]
    want: dict[str, int] = {}
    for _, reason in BAD + late:
        want[reason] = want.get(reason, 0) + 1
    # A bad datagram read in the same wake-up as a newer good one is not decoded: it counts as superseded.
    assert set(src.dropped) <= set(want) | {"superseded"}
    assert all(src.dropped[r] <= n for r, n in want.items())
    assert sum(src.dropped[r] for r in want) + src.dropped["superseded"] >= sum(want.values())


def _key(positions: np.ndarray) -> bytes:
    return np.nan_to_num(positions, nan=-999.0).tobytes()


def test_silence_after_tracking_yields_untracked_frames_and_stop_after_ends() -> None:
    with UdpSource("127.0.0.1", 0, timeout=0.02, stop_after=0.3) as src:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b'{"v": 1, "t": 100.0, "joints": {"Head": [0, 1, 2]}}', src.address)
        frames = list(src)
    assert frames[0].tracked and src.sender_time == 100.0
    lost = frames[1:]
    assert lost, "a silent source must report tracking loss"
    assert all(not f.tracked for f in lost)
    assert all(b.timestamp > a.timestamp for a, b in itertools.pairwise(frames))
    assert src.idle == len(lost) and src.accepted == 1 and not src.tracking


def test_no_untracked_frames_before_the_first_frame() -> None:
    with UdpSource("127.0.0.1", 0, timeout=0.02, stop_after=0.2) as src:
        assert list(src) == []
    assert src.idle == 0


def test_stop_from_another_thread_ends_iteration() -> None:
    src = UdpSource("127.0.0.1", 0, timeout=10.0, idle_frames=False)
    got: list[Skeleton] = []
    th = threading.Thread(target=lambda: got.extend(src), daemon=True)
    th.start()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(b'{"v": 1, "t": 0.5, "joints": {"Head": [0, 1, 2]}}', src.address)
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
    src.stop()
    th.join(timeout=5)
    src.close()
    assert not th.is_alive()
    assert len(got) == 1 and src.sender_time == 0.5
    np.testing.assert_array_equal(got[0].joint("Head"), [0.0, 1.0, 2.0])


# -- issue 13: time from the sender is never trusted -----------------------------------------------------


def test_sender_clock_places_frames_on_the_receivers_clock() -> None:
    clock = SenderClock(max_leap=1.0, confirm=3)
    assert clock.place(5000.0, 10.0) == 10.0  # the first frame: now
    assert clock.place(5000.1, 10.1) == pytest.approx(10.1)  # the sender's step
    assert clock.place(5000.5, 10.2) == pytest.approx(10.2)  # a sender running fast: never ahead of now
    with pytest.raises(FrameError) as e:
        clock.place(5000.5, 10.3)
    assert e.value.reason == "out_of_order"
    # A leap far ahead of the receiver's own step: dropped, and the session goes on unharmed.
    with pytest.raises(FrameError) as e:
        clock.place(1e9, 10.35)
    assert e.value.reason == "time_leap"
    # 0.1 s on from the last local time would be 10.3: a sender slower than the receiver lags at most 20 ms
    assert clock.place(5000.6, 10.4) == pytest.approx(10.38)
    assert clock.resyncs == 0


def test_sender_clock_resynchronises_a_restarted_sender(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("WARNING", logger="telearm.sources.udp")
    clock = SenderClock(max_leap=1.0, confirm=3)
    for k in range(10):
        clock.place(100.0 + k * 0.1, 1.0 + k * 0.1)
    last_local = clock.local_t
    for k in range(2):  # clock back at 0: dropped until three agree
        with pytest.raises(FrameError):
            clock.place(k * 0.1, 3.0 + k * 0.1)
    local = clock.place(0.2, 3.2)
    assert local == pytest.approx(3.2) and local > last_local
    assert clock.resyncs == 1 and clock.sender_t == 0.2
    assert "resynchronised" in caplog.records[-1].getMessage()
    assert clock.place(0.3, 3.3) == pytest.approx(3.3)


def test_two_strays_between_real_frames_never_resynchronise() -> None:
    clock = SenderClock(max_leap=1.0, confirm=3)
    clock.place(50.0, 1.0)
    for k in range(1, 20):
        with pytest.raises(FrameError):
            clock.place(1e9 + k, 1.0 + k * 0.01)  # a stray
        clock.place(50.0 + k * 0.01, 1.0 + k * 0.01 + 0.005)  # a real frame in between resets the count
    assert clock.resyncs == 0 and clock.sender_t == pytest.approx(50.19)


def _frame(t: float, head_y: float = 1.0) -> bytes:
    return json.dumps({"v": 1, "t": t, "joints": {"Head": [0.0, head_y, 2.0]}}).encode()


def test_hostile_times_neither_move_lock_out_nor_freeze_the_idle_timer() -> None:
    """The t=1e300 datagram of issue 13, a duplicate-key frame and a leap: dropped; the real frames all
    pass, and the untracked frames after the sender stops carry the receiver's advancing time."""
    hostile = [
        b'{"v": 1, "t": 1e300, "joints": {"Head": [9, 9, 9]}}',
        b'{"v":1,"t":1,"t":99999,"joints":{"Head":[9,9,9]}}',
        _frame(1e9, head_y=9.0),
    ]
    src = UdpSource("127.0.0.1", 0, timeout=0.05, stop_after=0.5)
    got: list[Skeleton] = []
    reader = threading.Thread(target=lambda: got.extend(src), daemon=True)
    reader.start()
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for k in range(30):
                s.sendto(_frame(10.0 + k / 30), src.address)
                if k % 10 == 5:
                    s.sendto(hostile[k // 10], src.address)
                time.sleep(1 / 60)
        reader.join(timeout=20)
    finally:
        src.close()
    assert not reader.is_alive()
    tracked = [f for f in got if f.tracked]
    assert src.accepted == len(tracked) == 30
    assert all(f.joint("Head")[1] == 1.0 for f in tracked), "a hostile pose got through"
    assert src.dropped == {"bad_time": 1, "duplicate_key": 1, "time_leap": 1}
    lost = got[len(tracked):]
    assert len(lost) >= 2 and all(not f.tracked for f in lost)
    stamps = np.array([f.timestamp for f in got])
    assert np.all(np.diff(stamps) > 0)
    assert stamps[-1] - stamps[len(tracked) - 1] >= 0.05  # the idle timer ran on after the last frame


def test_a_sender_run_twice_is_resynchronised_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("WARNING", logger="telearm.sources.udp")
    seq = read_skeletons(RECORDING)
    # At --speed 8 the sender's clock runs 8x faster than the receiver's, so a 150 ms stall of this loaded
    # machine already looks like a 1 s leap; allow for it: the restart (t back to 0) is what is tested.
    src = UdpSource("127.0.0.1", 0, timeout=0.05, idle_frames=False, max_leap=8.0)
    got: list[Skeleton] = []
    reader = threading.Thread(target=lambda: got.extend(src), daemon=True)
    reader.start()
    cmd = [sys.executable, str(SENDER), str(RECORDING), "--to", f"127.0.0.1:{src.address[1]}", "--speed", "8"]
    try:
        for _ in range(2):  # examples/udp_sender.py twice: its clock starts at 0 again
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
            assert proc.returncode == 0, proc.stderr
        deadline = time.monotonic() + 20
        while src.received < 2 * len(seq) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        src.stop()
        reader.join(timeout=5)
        src.close()
    assert src.resyncs == 1
    # The restarted run's first frames are dropped while its restart is confirmed (two, and more when the
    # consumer falls behind and reads several per wake-up); nothing else is lost but superseded frames.
    assert set(src.dropped) <= {"out_of_order", "superseded"} and src.dropped["out_of_order"] >= 2
    assert src.accepted == len(got) == src.received - sum(src.dropped.values())
    assert src.received == 2 * len(seq)
    assert src.sender_time == seq.timestamps[-1] - seq.timestamps[0]
    assert any("resynchronised" in r.getMessage() for r in caplog.records)


def test_a_flood_yields_the_newest_frame_and_counts_the_rest() -> None:
    with UdpSource("127.0.0.1", 0, timeout=10.0, idle_frames=False) as src:
        frames = iter(src)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(_frame(0.0), src.address)
            first = next(frames)
            n = 200  # the consumer is busy (not iterating) while these arrive
            for k in range(1, n + 1):
                s.sendto(_frame(k * 0.001, head_y=float(k)), src.address)
            time.sleep(0.2)
            newest = next(frames)
            s.sendto(_frame(1.0, head_y=-1.0), src.address)
            after = next(frames)
    assert first.joint("Head")[1] == 1.0
    assert newest.joint("Head")[1] == float(n) and src.sender_time is not None
    assert after.joint("Head")[1] == -1.0
    assert src.accepted == 3 and src.dropped["superseded"] == src.received - 3 > 0
