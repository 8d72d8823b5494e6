"""An emulated Dynamixel bus on a pseudo-terminal: servos that check every packet as a real one would.

It speaks both Protocol 1.0 and 2.0 device-side: it verifies each instruction packet's checksum (1.0) or
CRC-16 (2.0, with byte stuffing removed after the check), accepts only the instructions telearm may send
(ping, read, write, sync write, and sync read on 2.0), only ids on the bus, and only addresses and sizes
that are registers of the model's control table (``protocols.dynamixel_tables``). Everything else is
recorded as malformed, never silently accepted. Servos can be told to stop answering or to report an
overload, to test what the host does then. The CRC is the SDK's own routine; tests check it against the
e-Manual's example packets.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from telearm.links.pty_pair import open_pty_pair
from telearm.protocols.dynamixel import BROADCAST_ID, little_endian, sdk
from telearm.protocols.dynamixel_tables import MODELS, DynamixelModel, Register

PING, READ, WRITE, SYNC_READ, SYNC_WRITE, STATUS = 0x01, 0x02, 0x03, 0x82, 0x83, 0x55
OVERLOAD_BIT = 5
P2_ALERT = 0x80  # status-packet error byte: "a hardware error is set, read Hardware Error Status"


def crc16(data: bytes) -> int:
    """Protocol 2.0's CRC-16 (polynomial 0x8005), computed by the SDK's own routine."""
    return int(sdk().Protocol2PacketHandler().updateCRC(0, list(data), len(data)))


def p1_checksum(body: bytes) -> int:
    """Protocol 1.0: the inverted low byte of the sum of id, length, instruction and parameters."""
    return ~sum(body) & 0xFF


def stuff(body: bytes) -> bytes:
    """Protocol 2.0 byte stuffing: an FD after FF FF gets a second FD."""
    out = bytearray()
    for b in body:
        out.append(b)
        if b == 0xFD and out[-3:-1] == b"\xff\xff":
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and out[-3:-1] == b"\xff\xff" and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1
        i += 1
    return bytes(out)


@dataclass
class EmulatedServo:
    servo_id: int
    memory: dict[int, int] = field(default_factory=dict)  # register address -> value
    silent: bool = False
    overload: bool = False
    lose: int = 0  # status packets still to lose, one per request (a busy adapter), then answer again


class EmulatedDynamixelBus:
    """Servos ``ids`` of ``model`` on ``master_fd``; runs on its own thread once started."""

    def __init__(self, master_fd: int, model: str = "XM430-W350", ids: tuple[int, ...] = (1, 2, 3, 4)) -> None:
        self.fd = master_fd
        self.model: DynamixelModel = MODELS[model]
        self.version = self.model.protocol
        self.registers: dict[int, Register] = {
            r.address: r
            for r in (
                self.model.torque_enable,
                self.model.goal_position,
                self.model.speed,
                self.model.present_position,
                self.model.hardware_error,
            )
            if r is not None
        }
        centre = self.model.position_units // 2
        self.servos = {
            i: EmulatedServo(
                i, {self.model.present_position.address: centre, self.model.goal_position.address: centre}
            )
            for i in ids
        }
        self.packets: Counter[str] = Counter()
        self.malformed: list[str] = []
        #: (monotonic time, id, goal position units) for every goal written
        self.goals: list[tuple[float, int, int]] = []
        self._buf = bytearray()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="emulated-dynamixel", daemon=True)

    # -- control ---------------------------------------------------------------------------------------

    def start(self) -> EmulatedDynamixelBus:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def torque(self, servo_id: int) -> bool:
        with self._lock:
            return bool(self.servos[servo_id].memory.get(self.model.torque_enable.address, 0))

    def value(self, servo_id: int, register: Register) -> int:
        with self._lock:
            return self.servos[servo_id].memory.get(register.address, 0)

    def set_fault(
        self, servo_id: int, *, silent: bool | None = None, overload: bool | None = None, lose: int | None = None
    ) -> None:
        with self._lock:
            s = self.servos[servo_id]
            if lose is not None:
                s.lose = lose
            if silent is not None:
                s.silent = silent
            if overload is not None:
                s.overload = overload
                if self.model.hardware_error is not None:
                    s.memory[self.model.hardware_error.address] = (1 << OVERLOAD_BIT) if overload else 0

    # -- the wire --------------------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], 0.02)
            if not ready:
                continue
            try:
                chunk = os.read(self.fd, 4096)
            except OSError:
                return
            self._buf += chunk
            for packet in self._packets():
                reply = self._handle(packet)
                if reply:
                    os.write(self.fd, reply)

    def _packets(self) -> Iterator[tuple[int, int, bytes]]:
        """Complete, checked packets from the buffer as (id, instruction, parameters)."""
        head = b"\xff\xff\xfd\x00" if self.version == 2 else b"\xff\xff"
        while True:
            start = self._buf.find(head)
            if start < 0:
                if len(self._buf) > 3:
                    self._bad(f"{len(self._buf) - 3} bytes outside any packet")
                    del self._buf[:-3]
                return
            if start > 0:
                self._bad(f"{start} bytes before a header")
                del self._buf[:start]
            got = self._one(head)
            if got is None:
                return
            if got != ():
                yield got  # type: ignore[misc]

    def _one(self, head: bytes) -> tuple[int, int, bytes] | tuple[()] | None:
        """One packet at the start of the buffer: the packet, () if it was bad (and dropped), None if the
        packet is not complete yet."""
        buf = self._buf
        if self.version == 2:
            if len(buf) < 7:
                return None
            length = buf[5] | buf[6] << 8
            total = 7 + length
            if len(buf) < total:
                return None
            raw = bytes(buf[:total])
            del buf[:total]
            if length < 3:
                return self._bad("length below 3")
            if crc16(raw[:-2]) != (raw[-2] | raw[-1] << 8):
                return self._bad("CRC mismatch")
            body = unstuff(raw[8:-2])
            return raw[4], raw[7], body
        if len(buf) < 4:
            return None
        length = buf[3]
        total = 4 + length
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        del buf[:total]
        if length < 2:
            return self._bad("length below 2")
        if p1_checksum(raw[2:-1]) != raw[-1]:
            return self._bad("checksum mismatch")
        return raw[2], raw[4], raw[5:-1]

    def _bad(self, why: str) -> tuple[()]:
        with self._lock:
            self.malformed.append(why)
        return ()

    def _register(self, address: int, size: int) -> Register | None:
        reg = self.registers.get(address)
        return reg if reg is not None and reg.size == size else None

    def _write(self, servo: EmulatedServo, reg: Register, data: bytes) -> None:
        value = int.from_bytes(data, "little")
        servo.memory[reg.address] = value
        if reg == self.model.goal_position:
            if not 0 <= value < self.model.position_units:
                self.malformed.append(
                    f"goal {value} outside 0..{self.model.position_units - 1} on id {servo.servo_id}"
                )
            self.goals.append((time.monotonic(), servo.servo_id, value))
        # The emulated servo reaches its goal at once while torque is on.
        if servo.memory.get(self.model.torque_enable.address, 0):
            servo.memory[self.model.present_position.address] = servo.memory.get(
                self.model.goal_position.address, 0
            )

    def _handle(self, packet: tuple[int, int, bytes]) -> bytes:
        dxl_id, inst, params = packet
        with self._lock:
            if dxl_id != BROADCAST_ID and dxl_id not in self.servos:
                self.malformed.append(f"id {dxl_id} not on the bus")
                return b""
            if inst == SYNC_WRITE:
                return self._sync_write(dxl_id, params)
            if inst == SYNC_READ and self.version == 2:
                return self._sync_read(dxl_id, params)
            if dxl_id == BROADCAST_ID:
                self.malformed.append(f"instruction {inst:#04x} to the broadcast id")
                return b""
            servo = self.servos[dxl_id]
            if inst == PING:
                self.packets["ping"] += 1
                # 2.0 answers a ping with its model number and firmware version (XM430-W350: 1020, v45).
                return self._status(servo, bytes([*little_endian(1020, 2), 45]) if self.version == 2 else b"")
            if inst in (READ, WRITE):
                addr_size = 2 if self.version == 2 else 1
                address = int.from_bytes(params[:addr_size], "little")
                if inst == READ:
                    size = int.from_bytes(params[addr_size : 2 * addr_size], "little")
                    reg = self._register(address, size)
                    if reg is None:
                        self.malformed.append(f"read of {size} bytes at address {address}")
                        return b""
                    self.packets["read"] += 1
                    return self._status(servo, bytes(little_endian(servo.memory.get(address, 0), size)))
                payload = params[addr_size:]
                reg = self._register(address, len(payload))
                if reg is None:
                    self.malformed.append(f"write of {len(payload)} bytes at address {address}")
                    return b""
                self.packets["write"] += 1
                self._write(servo, reg, payload)
                return self._status(servo, b"")
            self.malformed.append(f"instruction {inst:#04x}")
            return b""

    def _sync_write(self, dxl_id: int, params: bytes) -> bytes:
        if dxl_id != BROADCAST_ID:
            self.malformed.append("sync write not to the broadcast id")
            return b""
        if self.version == 2:
            address, size, rest = params[0] | params[1] << 8, params[2] | params[3] << 8, params[4:]
        else:
            address, size, rest = params[0], params[1], params[2:]
        reg = self._register(address, size)
        if reg is None or not rest or len(rest) % (size + 1):
            self.malformed.append(f"sync write of {size} bytes at address {address} ({len(rest)} bytes of data)")
            return b""
        self.packets["sync write"] += 1
        for k in range(0, len(rest), size + 1):
            target = rest[k]
            if target not in self.servos:
                self.malformed.append(f"sync write to id {target}, not on the bus")
                continue
            self._write(self.servos[target], reg, rest[k + 1 : k + 1 + size])
        return b""

    def _sync_read(self, dxl_id: int, params: bytes) -> bytes:
        address, size, ids = params[0] | params[1] << 8, params[2] | params[3] << 8, params[4:]
        if dxl_id != BROADCAST_ID or self._register(address, size) is None or not ids:
            self.malformed.append(f"sync read of {size} bytes at address {address}")
            return b""
        self.packets["sync read"] += 1
        out = bytearray()
        for target in ids:
            if target in self.servos:
                s = self.servos[target]
                out += self._status(s, bytes(little_endian(s.memory.get(address, 0), size)))
        return bytes(out)

    def _status(self, servo: EmulatedServo, data: bytes) -> bytes:
        if servo.silent:
            return b""
        if servo.lose > 0:
            servo.lose -= 1
            return b""
        if self.version == 2:
            error = P2_ALERT if servo.overload else 0
            body = stuff(bytes([STATUS, error]) + data)
            head = b"\xff\xff\xfd\x00" + bytes([servo.servo_id]) + bytes(little_endian(len(body) + 2, 2))
            packet = head + body
            crc = crc16(packet)
            return packet + bytes([crc & 0xFF, crc >> 8])
        error = (1 << OVERLOAD_BIT) if servo.overload else 0
        body = bytes([servo.servo_id, len(data) + 2, error]) + data
        return b"\xff\xff" + body + bytes([p1_checksum(body)])


@contextmanager
def emulated_dynamixel_bus(
    model: str = "XM430-W350", ids: tuple[int, ...] = (1, 2, 3, 4)
) -> Iterator[tuple[str, EmulatedDynamixelBus]]:
    """An emulated bus on a fresh pty; yields (serial port path, bus)."""
    master, slave, path = open_pty_pair()
    bus = EmulatedDynamixelBus(master, model, ids).start()
    try:
        yield path, bus
    finally:
        bus.stop()
        os.close(master)
        os.close(slave)
