"""A UDP proxy on loopback that loses, delays, reorders and partitions datagrams, for fault tests.

The stations speak QUIC (UDP), so putting this proxy between them injects real packet faults into the
encrypted transport without touching it: the operator connects to the proxy's port, the proxy forwards to
the robot's port. It only ever binds and forwards to loopback addresses. Faults are drawn from a seeded
random generator so a run can be repeated; ``partition(seconds)`` drops everything for that long.
With ``record=True`` it keeps every datagram it forwarded towards the target, and ``replay()`` sends them
all again on the same path: what an attacker on the wire can do with captured traffic.
"""

from __future__ import annotations

import heapq
import ipaddress
import random
import select
import socket
import threading
import time
from dataclasses import dataclass


@dataclass
class Faults:
    """What the proxy does to each datagram, in both directions."""

    loss: float = 0.0  # probability a datagram is dropped
    delay_s: float = 0.0  # fixed one-way delay added
    jitter_s: float = 0.0  # uniform extra delay in [0, jitter_s): with a delay, this also reorders
    reorder: float = 0.0  # probability a datagram is held back by ``reorder_s`` so later ones overtake it
    reorder_s: float = 0.02


@dataclass
class ProxyCounters:
    forwarded: int = 0
    dropped: int = 0
    partitioned: int = 0
    reordered: int = 0


def _loopback(host: str) -> str:
    if not ipaddress.ip_address(host).is_loopback:
        raise ValueError(f"the fault proxy works on loopback only, not {host}")
    return host


class FaultProxy:
    """Forwards UDP between clients of ``listen_port`` and ``target``; start() runs it on a thread."""

    def __init__(
        self,
        target_port: int,
        faults: Faults | None = None,
        host: str = "127.0.0.1",
        seed: int = 1,
        record: bool = False,
    ) -> None:
        self.host = _loopback(host)
        self.target = (host, target_port)
        self.faults = faults or Faults()
        self.counters = ProxyCounters()
        self._rng = random.Random(seed)
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind((host, 0))
        self.port = int(self._front.getsockname()[1])
        self._backs: dict[tuple[str, int], socket.socket] = {}  # client address -> its socket to the target
        self._clients: dict[socket.socket, tuple[str, int]] = {}
        self._queue: list[tuple[float, int, socket.socket, tuple[str, int], bytes]] = []
        self._n = 0
        self.record = record
        self.recorded: list[tuple[socket.socket, bytes]] = []
        self._partition_until = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)

    def start(self) -> FaultProxy:
        self._thread.start()
        return self

    def partition(self, seconds: float) -> None:
        """Drop every datagram, both ways, for ``seconds`` from now."""
        with self._lock:
            self._partition_until = time.monotonic() + seconds

    def replay(self) -> int:
        """Send every recorded datagram to the target again, in order; how many were sent."""
        with self._lock:
            captured = list(self.recorded)
        for back, data in captured:
            back.sendto(data, self.target)
            time.sleep(0.0005)
        return len(captured)

    def set_faults(self, faults: Faults) -> None:
        with self._lock:
            self.faults = faults

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for s in [self._front, *self._backs.values()]:
            s.close()

    def __enter__(self) -> FaultProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _schedule(self, now: float, out: socket.socket, dest: tuple[str, int], data: bytes) -> None:
        with self._lock:
            f = self.faults
            if now < self._partition_until:
                self.counters.partitioned += 1
                return
        if f.loss and self._rng.random() < f.loss:
            self.counters.dropped += 1
            return
        due = now + f.delay_s + (self._rng.random() * f.jitter_s if f.jitter_s else 0.0)
        if f.reorder and self._rng.random() < f.reorder:
            due += f.reorder_s
            self.counters.reordered += 1
        self._n += 1
        heapq.heappush(self._queue, (due, self._n, out, dest, data))

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, out, dest, data = heapq.heappop(self._queue)
                try:
                    out.sendto(data, dest)
                    self.counters.forwarded += 1
                except OSError:
                    self.counters.dropped += 1
            wait = min(0.005, max(0.0, self._queue[0][0] - now)) if self._queue else 0.005
            ready, _, _ = select.select([self._front, *self._clients], [], [], wait)
            now = time.monotonic()
            for sock in ready:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._front:
                    back = self._backs.get(addr)
                    if back is None:
                        back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                        back.bind((self.host, 0))
                        self._backs[addr] = back
                        self._clients[back] = addr
                    if self.record:
                        with self._lock:
                            self.recorded.append((back, data))
                    self._schedule(now, back, self.target, data)
                else:
                    self._schedule(now, self._front, self._clients[sock], data)
