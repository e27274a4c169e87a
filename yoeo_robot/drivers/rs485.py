"""Kinova Gen2 actuator RS-485 protocol, and a python-can bus over a serial RS-485 bridge.

A message is 20 bytes, little-endian: ``int16 Command; uint8 Source; uint8 Destination;``
16 data bytes (read as four float32 or four uint32). The host is address 0x00, the joint
actuators 0x10..0x15. Over a USB-to-RS-485 bridge (115200 baud, 8 data bits, even parity,
2 stop bits) the frames travel raw, back to back, with no checksum; a frame is accepted
only if its command is known, it goes between the host and an actuator, and its data is
consistent (a position command carries the same finite angle twice). A rejected frame is
skipped byte by byte until the stream is back in step, and bytes left over when the line
falls silent (a torn frame) are dropped.

On the python-can side a frame is a CAN FD :class:`can.Message` with a 16-byte payload and
the extended id ``command << 16 | source << 8 | destination``, so the same driver code runs
on :class:`Rs485SerialBus` (the real bridge), on python-can's ``virtual`` bus (tests, dry
runs), and its traffic can be logged with python-can's writers and read back.

Data layouts used here (Kinova's RS-485 protocol; the examples of its SDK):

* 0x10 / 0x14 position command: float[0] = float[1] = target angle [deg]; uint[2] flags
  (1 asks 0x14 for the extended answer); uint[3] = 0.
* 0x02, 0x11, 0x15 answers: float[0] current [A], float[1] position [deg], float[2] speed
  [deg/s], float[3] torque [N m]. Kinova's examples read 0x15 so (and its header calls 0x02
  "position with current, speed and torque"); 0x11 is documented as position and current
  only, so of 0x11 the driver uses the position alone. 0x16 and 0x17 carry
  PWM/encoder/accelerometer values and the motor current/absolute position.
* 0x3F ACK, 0x3E NACK: uint[0] the command they answer.
"""

from __future__ import annotations

import math
import select
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from yoeo_robot.drivers.errors import DriverFault, LinkLost

__all__ = [
    "ACK",
    "ALL_VALUES_1",
    "ALL_VALUES_2",
    "ALL_VALUES_3",
    "CLEAR_FAULT",
    "FRAME_SIZE",
    "GET_ACTUAL_POSITION",
    "HOST",
    "JOINT_ADDRESSES",
    "NACK",
    "POSITION_COMMAND",
    "POSITION_COMMAND_ALL_VALUES",
    "POSITION_CURRENT",
    "SEND_ACTUAL_POSITION",
    "FrameError",
    "Rs485Message",
    "Rs485SerialBus",
    "frame_time_s",
    "read_bus_log",
]

FRAME_SIZE = 20
_READ_CHUNK = 256
BITS_PER_BYTE = 12  # 8E2: start + 8 data + parity + 2 stop
HOST = 0x00
JOINT_ADDRESSES = (0x10, 0x11, 0x12, 0x13, 0x14, 0x15)
ACTUATOR_RANGE = range(0x10, 0x20)

SET_ADDRESS = 0x00
GET_ACTUAL_POSITION = 0x01
SEND_ACTUAL_POSITION = 0x02
START_ASSERV = 0x03
STOP_ASSERV = 0x04
POSITION_COMMAND = 0x10
POSITION_CURRENT = 0x11
POSITION_COMMAND_ALL_VALUES = 0x14
ALL_VALUES_1 = 0x15
ALL_VALUES_2 = 0x16
ALL_VALUES_3 = 0x17
REPORT_ERROR = 0x30
CLEAR_FAULT = 0x33
NACK = 0x3E
ACK = 0x3F

COMMAND_NAMES = {
    SET_ADDRESS: "SET_ADDRESS",
    GET_ACTUAL_POSITION: "GET_ACTUALPOSITION",
    SEND_ACTUAL_POSITION: "SEND_ACTUALPOSITION",
    START_ASSERV: "START_ASSERV",
    STOP_ASSERV: "STOP_ASSERV",
    POSITION_COMMAND: "POSITION_COMMAND",
    POSITION_CURRENT: "SEND_POSITION_CURRENT",
    POSITION_COMMAND_ALL_VALUES: "POSITION_COMMAND_ALL_VALUES",
    ALL_VALUES_1: "SEND_ALL_VALUES_1",
    ALL_VALUES_2: "SEND_ALL_VALUES_2",
    ALL_VALUES_3: "SEND_ALL_VALUES_3",
    REPORT_ERROR: "REPORT_ERROR",
    CLEAR_FAULT: "CLEAR_FAULT_FLAG",
    NACK: "NACK",
    ACK: "ACK",
}
# Only the commands this driver speaks are accepted on the wire: with raw frames and no
# checksum, a narrow set (and the data checks below) is what keeps the stream in step.
HOST_COMMANDS = frozenset(
    {GET_ACTUAL_POSITION, POSITION_COMMAND, POSITION_COMMAND_ALL_VALUES, CLEAR_FAULT}
)
ACTUATOR_REPLIES = frozenset(
    {SEND_ACTUAL_POSITION, POSITION_CURRENT, ALL_VALUES_1, ALL_VALUES_2, ALL_VALUES_3,
     REPORT_ERROR, NACK, ACK}
)  # fmt: skip
POSITION_COMMANDS = frozenset({POSITION_COMMAND, POSITION_COMMAND_ALL_VALUES})
POSITION_REPLIES = frozenset({SEND_ACTUAL_POSITION, POSITION_CURRENT, ALL_VALUES_1})
EMPTY_REQUESTS = frozenset({GET_ACTUAL_POSITION, CLEAR_FAULT})
_PLAUSIBLE = 1e5  # |angle| [deg], |speed| [deg/s], |current| [A], |torque| [N m]


class FrameError(DriverFault):
    """Bytes or a message that are not a valid RS-485 frame of this protocol."""


def frame_time_s(baudrate: int) -> float:
    """Time one 20-byte frame takes on the wire at ``baudrate`` with 8E2 framing [s]."""
    return FRAME_SIZE * BITS_PER_BYTE / float(baudrate)


@dataclass(frozen=True)
class Rs485Message:
    """One RS-485 message.

    Attributes:
        command: command id (0x10 position command ...).
        source, destination: addresses (0x00 host, 0x10..0x15 joints).
        data: the 16 data bytes.
    """

    command: int
    source: int
    destination: int
    data: bytes = bytes(16)

    def __post_init__(self) -> None:
        if len(self.data) != 16:
            raise FrameError(f"RS-485 data must be 16 bytes, got {len(self.data)}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def pack(
        cls, command: int, source: int, destination: int, values: Iterable[float | int] = ()
    ) -> Rs485Message:
        """Data from up to four values: a float is packed as float32, an int as uint32."""
        items = list(values)
        if len(items) > 4:
            raise FrameError(f"at most four data values, got {len(items)}")
        items += [0] * (4 - len(items))
        raw = b"".join(
            struct.pack("<f", v) if isinstance(v, float) else struct.pack("<I", v & 0xFFFFFFFF)
            for v in items
        )
        return cls(command, source, destination, raw)

    @classmethod
    def position_command(
        cls, address: int, position_deg: float, *, command: int = POSITION_COMMAND
    ) -> Rs485Message:
        """Move actuator ``address`` to ``position_deg`` (0x10, or 0x14 with all values)."""
        flags = 1 if command == POSITION_COMMAND_ALL_VALUES else 0
        p = float(position_deg)
        return cls.pack(command, HOST, address, (p, p, flags, 0))

    @classmethod
    def get_actual_position(cls, address: int) -> Rs485Message:
        return cls.pack(GET_ACTUAL_POSITION, HOST, address)

    @classmethod
    def clear_fault(cls, address: int) -> Rs485Message:
        return cls.pack(CLEAR_FAULT, HOST, address)

    @classmethod
    def state_reply(
        cls,
        command: int,
        address: int,
        *,
        current_a: float,
        position_deg: float,
        speed_deg_s: float,
        torque_nm: float,
    ) -> Rs485Message:
        """An actuator's answer carrying its state (0x02, 0x11, 0x15)."""
        values = (float(current_a), float(position_deg), float(speed_deg_s), float(torque_nm))
        return cls.pack(command, address, HOST, values)

    @classmethod
    def ack(cls, address: int, answered: int, *, negative: bool = False) -> Rs485Message:
        return cls.pack(NACK if negative else ACK, address, HOST, (answered,))

    # ------------------------------------------------------------------ views
    @property
    def floats(self) -> tuple[float, float, float, float]:
        return struct.unpack("<4f", self.data)

    @property
    def words(self) -> tuple[int, int, int, int]:
        return struct.unpack("<4I", self.data)

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"0x{self.command:02x}")

    def __str__(self) -> str:
        return (
            f"{self.name} 0x{self.source:02x}->0x{self.destination:02x} "
            f"[{', '.join(f'{v:.4g}' for v in self.floats)}]"
        )

    # ------------------------------------------------------------------ validation
    def validate(self) -> Rs485Message:
        """Raise :class:`FrameError` unless this is a well-formed message; return self."""
        if self.command in HOST_COMMANDS:
            if self.source != HOST or self.destination not in ACTUATOR_RANGE:
                raise FrameError(f"{self.name} must go from the host to an actuator: {self}")
        elif self.command in ACTUATOR_REPLIES:
            if self.source not in ACTUATOR_RANGE or self.destination != HOST:
                raise FrameError(f"{self.name} must go from an actuator to the host: {self}")
        else:
            raise FrameError(f"unknown RS-485 command 0x{self.command:04x}")
        f, w = self.floats, self.words
        if self.command in POSITION_COMMANDS:
            if not (math.isfinite(f[0]) and f[0] == f[1] and abs(f[0]) < _PLAUSIBLE):
                raise FrameError(f"position command with inconsistent angle copies: {self}")
            if w[2] > 1 or w[3] != 0:
                raise FrameError(f"position command with unknown flags: {self}")
        elif self.command in EMPTY_REQUESTS and any(self.data):
            raise FrameError(f"{self.name} carries data: {self}")
        elif self.command in POSITION_REPLIES:
            if not all(math.isfinite(v) and abs(v) < _PLAUSIBLE for v in f):
                raise FrameError(f"state answer with a non-finite value: {self}")
        elif self.command in (ACK, NACK):
            if w[0] not in HOST_COMMANDS or any(w[1:]):
                raise FrameError(f"{self.name} of an unknown command: {self}")
        return self

    # ------------------------------------------------------------------ encodings
    def to_bytes(self) -> bytes:
        """The 20 raw bytes on the wire."""
        return struct.pack("<hBB", self.command, self.source, self.destination) + self.data

    @classmethod
    def from_bytes(cls, raw: bytes | bytearray | memoryview) -> Rs485Message:
        """Decode and validate 20 raw bytes; :class:`FrameError` when they are not a frame."""
        if len(raw) != FRAME_SIZE:
            raise FrameError(f"an RS-485 frame is {FRAME_SIZE} bytes, got {len(raw)}")
        command, source, destination = struct.unpack_from("<hBB", raw)
        return cls(command, source, destination, bytes(raw[4:20])).validate()

    def to_can(self, *, timestamp: float | None = None, is_rx: bool = False) -> can.Message:
        """This message as a CAN FD frame with a 16-byte payload."""
        if not 0 <= self.command < 0x2000:
            raise FrameError(f"command 0x{self.command:x} does not fit a 29-bit CAN id")
        return can.Message(
            timestamp=time.time() if timestamp is None else timestamp,
            arbitration_id=(self.command << 16) | (self.source << 8) | self.destination,
            is_extended_id=True,
            is_fd=True,
            dlc=16,
            data=self.data,
            is_rx=is_rx,
        )

    @classmethod
    def from_can(cls, msg: can.Message) -> Rs485Message:
        """Decode and validate a CAN FD frame made by :meth:`to_can`."""
        if not msg.is_extended_id or len(msg.data) != 16:
            raise FrameError(
                f"not an RS-485 frame: id 0x{msg.arbitration_id:x}, {len(msg.data)} data bytes"
            )
        ident = msg.arbitration_id
        return cls(
            (ident >> 16) & 0x1FFF, (ident >> 8) & 0xFF, ident & 0xFF, bytes(msg.data)
        ).validate()


class Rs485SerialBus(can.BusABC):
    """python-can bus over a USB-to-RS-485 bridge: raw 20-byte frames, 8E2.

    Args:
        channel: serial device (``/dev/ttyUSB0``); ignored when ``port`` is given.
        baudrate: line speed [baud].
        port: an already open serial-like object with ``fileno()``, a non-blocking
            ``read(n)``, ``write(b)`` and ``close()``, e.g. one end of a pseudo-terminal.

    Attributes:
        stats: frames sent/received, frames rejected and bytes discarded while resyncing.
    """

    def __init__(
        self,
        channel: str | None = None,
        *,
        baudrate: int = 115200,
        port: Any = None,
        **kwargs: object,
    ) -> None:
        if port is None:
            import serial

            if channel is None:
                raise ValueError("Rs485SerialBus needs a channel (serial device) or a port")
            try:
                port = serial.Serial(
                    channel,
                    baudrate=baudrate,
                    bytesize=serial.EIGHTBITS,
                    parity=serial.PARITY_EVEN,
                    stopbits=serial.STOPBITS_TWO,
                    timeout=0.0,
                    write_timeout=1.0,
                )
            except (serial.SerialException, OSError) as exc:
                raise LinkLost(f"cannot open RS-485 bridge {channel}: {exc}") from None
        self.port = port
        self.baudrate = baudrate
        self.channel_info = f"RS-485 {channel or port} {baudrate} baud 8E2"
        self._buffer = bytearray()
        self._last_byte_t = 0.0
        # silence that ends a torn frame: three frame times, at least 5 ms of OS jitter
        self.gap_s = max(3 * frame_time_s(baudrate), 0.005)
        self.stats = {"tx": 0, "rx": 0, "rejected": 0, "discarded_bytes": 0}
        super().__init__(channel=channel or "rs485", **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        frame = Rs485Message.from_can(msg).to_bytes()
        try:
            self.port.write(frame)
        except OSError as exc:
            raise LinkLost(f"RS-485 write failed: {exc}") from None
        self.stats["tx"] += 1

    def _take_frame(self) -> Rs485Message | None:
        resyncing = False
        while len(self._buffer) >= FRAME_SIZE:
            try:
                message = Rs485Message.from_bytes(self._buffer[:FRAME_SIZE])
            except FrameError:
                if not resyncing:
                    self.stats["rejected"] += 1
                    resyncing = True
                del self._buffer[0]
                self.stats["discarded_bytes"] += 1
                continue
            del self._buffer[:FRAME_SIZE]
            return message
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            message = self._take_frame()
            if message is not None:
                self.stats["rx"] += 1
                return message.to_can(is_rx=True), False
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                ready, _, _ = select.select([self.port.fileno()], [], [], remaining)
                chunk = self.port.read(_READ_CHUNK) if ready else b""
            except (OSError, ValueError) as exc:
                raise LinkLost(f"RS-485 read failed: {exc}") from None
            now = time.monotonic()
            if chunk:
                if self._buffer and now - self._last_byte_t > self.gap_s:
                    # a frame goes out in one piece: bytes left before a silence are a torn frame
                    self.stats["rejected"] += 1
                    self.stats["discarded_bytes"] += len(self._buffer)
                    self._buffer.clear()
                self._last_byte_t = now
                self._buffer.extend(chunk)
            elif deadline is not None and now >= deadline:
                return None, False

    def shutdown(self) -> None:
        super().shutdown()
        self.port.close()


def read_bus_log(path: str | Path) -> list[tuple[bool, Rs485Message]]:
    """Frames of a python-can log file (.asc, .log, .blf, .csv ...): (received?, message)."""
    out: list[tuple[bool, Rs485Message]] = []
    with can.LogReader(str(path)) as reader:
        for msg in reader:
            out.append((bool(msg.is_rx), Rs485Message.from_can(msg)))
    return out
