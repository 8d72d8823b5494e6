"""The host's end of a Dynamixel bus: the pipeline's sync writes out, servo state read back, via the SDK.

Dynamixel replies are binary status packets answering a request, not lines, so this link does not read in
the background like :class:`~telearm.links.serial_link.SerialLink`: it asks. ``request`` (what the live
commands call to settle) reads every servo's present position and error state; ``poll_s`` > 0 also reads
it on a background thread while the loop runs, sharing the port under a lock. A servo that does not answer
or reports an error is counted (``counts``: ``OK``, ``ERR TIMEOUT``, ``ERR OVERLOAD`` ...) and listed in
``faults``, and the loop goes on. A read with no valid status packet is asked again up to ``read_retries``
times first (``retries`` counts them): one status packet lost on a busy adapter is not a silent servo.
Closing the link makes the servos limp (Torque Enable off), as a Dynamixel robot is left at the end of a
session.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Sequence

from telearm.errors import LinkError
from telearm.protocols.base import ChannelState, Reply
from telearm.protocols.dynamixel import Dynamixel, sdk
from telearm.protocols.dynamixel_tables import P1_ERROR_BITS, P2_HARDWARE_ERROR_BITS

COMM_SUCCESS = 0


class DynamixelLink:
    """A Dynamixel bus on ``port`` (a USB2Dynamixel/U2D2 adapter, or a pty in tests)."""

    def __init__(
        self,
        port: str,
        baud: int,
        protocol: Dynamixel,
        ids: Sequence[int] = (),
        poll_s: float = 0.0,
        read_retries: int = 2,
    ):
        if read_retries < 0:
            raise ValueError(f"read_retries must be >= 0, not {read_retries}")
        self._sdk = sdk()
        self.read_retries = read_retries
        self.retries = 0
        self.name = port
        self.protocol = protocol
        self.ids = tuple(int(i) for i in ids)
        self.counts: Counter[str] = Counter()
        self.faults: dict[int, str] = {}
        self.bytes_written = 0
        self._port = self._sdk.PortHandler(port)
        try:
            opened = self._port.openPort() and self._port.setBaudRate(baud)
        except Exception as e:  # pyserial's SerialException and OSError, from inside the SDK
            raise LinkError(f"cannot open Dynamixel bus {port}: {e}") from None
        if not opened:
            raise LinkError(f"cannot open Dynamixel bus {port} at {baud} baud (the SDK supports standard rates)")
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._poller: threading.Thread | None = None
        if poll_s > 0:
            self._poller = threading.Thread(
                target=self._poll, args=(poll_s,), name=f"dxl-poll {port}", daemon=True
            )
            self._poller.start()

    def write(self, data: bytes) -> None:
        with self._lock:
            try:
                n = self._port.writePort(list(data))
            except Exception as e:
                raise LinkError(f"Dynamixel bus {self.name}: write failed: {e}") from None
        if n != len(data):
            raise LinkError(f"Dynamixel bus {self.name}: wrote {n} of {len(data)} bytes")
        self.bytes_written += len(data)

    def _read(self, servo_id: int, address: int, size: int) -> tuple[int | None, int]:
        for attempt in range(self.read_retries + 1):
            if attempt:
                self.retries += 1
            data, result, error = self.protocol.packet_handler.readTxRx(self._port, servo_id, address, size)
            if result == COMM_SUCCESS:
                return int.from_bytes(bytes(data[:size]), "little"), error
        return None, error

    def _fault(self, servo_id: int, error: int, hardware: int) -> str | None:
        if self.protocol.version == 1:
            bits = [name for b, name in P1_ERROR_BITS.items() if error >> b & 1]
        else:
            bits = [name for b, name in P2_HARDWARE_ERROR_BITS.items() if hardware >> b & 1]
        return " ".join(bits) or None

    def state(self) -> list[ChannelState]:
        """Every servo's present position (servo degrees) and torque; faults and counts updated."""
        model = self.protocol.model
        out = []
        for i in self.ids or tuple(sorted(self.protocol.attached)):
            with self._lock:
                pos, error = self._read(i, model.present_position.address, model.present_position.size)
                hardware = 0
                if pos is not None and model.hardware_error is not None and error & 0x80:
                    hw, _ = self._read(i, model.hardware_error.address, model.hardware_error.size)
                    hardware = hw or 0
            if pos is None:
                self.counts["ERR TIMEOUT"] += 1
                self.faults[i] = "no answer"
                continue
            fault = self._fault(i, error, hardware)
            if fault:
                for name in fault.split():
                    self.counts[f"ERR {name}"] += 1
                self.faults[i] = fault
            else:
                self.counts["OK"] += 1
                self.faults.pop(i, None)
            angle = self.protocol.angle(pos)
            out.append(ChannelState(i, angle, angle, i in self.protocol.attached))
        return out

    def _poll(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            self.state()

    def replies(self) -> list[Reply]:
        return []

    def request(self, data: bytes, kind: str, timeout: float = 1.0) -> Reply:
        """``kind`` "POS": every servo's state, read now (``data`` is unused: reads are per servo)."""
        if kind != "POS":
            raise ValueError(f"a Dynamixel bus answers only state requests (POS), not {kind!r}")
        channels = self.state()
        if not channels:
            raise TimeoutError(f"no Dynamixel servo answered on {self.name}")
        return Reply("POS", channels=tuple(channels))

    def read_state(self, timeout: float = 1.0) -> Reply | None:
        channels = self.state()
        return Reply("POS", channels=tuple(channels)) if channels else None

    def close(self) -> None:
        self._stop.set()
        if self._poller is not None:
            self._poller.join(timeout=2.0)
        try:
            limp = self.protocol.torque(sorted(self.protocol.attached), False)
            if limp:
                self.write(limp)
                time.sleep(len(limp) * 10 / max(self._port.getBaudRate(), 1))
        finally:
            self._port.closePort()

    def __enter__(self) -> DynamixelLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
