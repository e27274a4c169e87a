"""An emulated set of Kinova Gen2 joint actuators answering on an RS-485 bus.

Serves the host side of :mod:`yoeo_robot.drivers.rs485` on any python-can bus (the
``virtual`` bus in tests and dry runs, or a :class:`~yoeo_robot.drivers.rs485.Rs485SerialBus`
over a pseudo-terminal to exercise the real framing). Each actuator follows its position
target with a first-order response (time constant ~30 ms) under its speed limit, answers
0x01 with 0x02, 0x10 with 0x11, 0x14 with 0x15/0x16/0x17, 0x33 with ACK, and NACKs a
position command whose two angle copies differ, that jumps further than
``max_jump_deg`` from where the actuator is, or that arrives while it is in fault.

Each answer carrying a state reports the actuator's current, position, speed and a torque
the test sets (:meth:`ActuatorSetEmulator.set_torque`: a load, or an obstacle pushed on).

Fault injection: :meth:`ActuatorSetEmulator.inject_fault`, :meth:`nack_next`,
:meth:`silence`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import can
import numpy as np

from yoeo_robot.drivers.rs485 import (
    ALL_VALUES_1,
    ALL_VALUES_2,
    ALL_VALUES_3,
    CLEAR_FAULT,
    GET_ACTUAL_POSITION,
    JOINT_ADDRESSES,
    POSITION_COMMAND,
    POSITION_COMMAND_ALL_VALUES,
    POSITION_CURRENT,
    SEND_ACTUAL_POSITION,
    FrameError,
    Rs485Message,
)

__all__ = ["ActuatorSetEmulator", "EmulatedActuator"]

DEFAULT_SPEED_DEG_S = (36.0, 36.0, 36.0, 48.0, 48.0, 48.0)


class EmulatedActuator:
    """One joint actuator: position [deg], speed [deg/s], target, torque [N m], fault flag."""

    def __init__(
        self, address: int, position_deg: float, max_speed_deg_s: float, time_constant_s: float
    ) -> None:
        self.address = address
        self.position_deg = float(position_deg)
        self.target_deg = float(position_deg)
        self.speed_deg_s = 0.0
        self.max_speed_deg_s = float(max_speed_deg_s)
        self.time_constant_s = float(time_constant_s)
        self.fault = False
        self.commands = 0
        self.torque_nm = 0.0

    def advance(self, dt_s: float) -> None:
        """Integrate ``dt_s`` [s] in 1 ms steps toward the target."""
        steps = max(1, int(np.ceil(dt_s / 0.001)))
        h = dt_s / steps
        for _ in range(steps):
            v = (self.target_deg - self.position_deg) / self.time_constant_s
            v = float(np.clip(v, -self.max_speed_deg_s, self.max_speed_deg_s))
            self.speed_deg_s = 0.0 if self.fault else v
            self.position_deg += self.speed_deg_s * h


class ActuatorSetEmulator:
    """Actuators 0x10..0x15 on ``bus``; see the module docstring.

    Args:
        bus: the python-can bus to serve.
        addresses: actuator addresses.
        initial_deg: start angles [deg].
        max_speed_deg_s: per-actuator speed limits [deg/s].
        time_constant_s: position response time constant [s].
        max_jump_deg: a position command further than this from the actuator is NACKed.
        clock: time source [s] (monotonic).
    """

    def __init__(
        self,
        bus: can.BusABC,
        *,
        addresses: Iterable[int] = JOINT_ADDRESSES,
        initial_deg: Iterable[float] = (275.0, 167.5, 57.5, 241.0, 82.7, 75.5),
        max_speed_deg_s: Iterable[float] = DEFAULT_SPEED_DEG_S,
        time_constant_s: float = 0.03,
        max_jump_deg: float = 20.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.bus = bus
        self.clock = clock
        self.max_jump_deg = max_jump_deg
        self.actuators = {
            a: EmulatedActuator(a, p, s, time_constant_s)
            for a, p, s in zip(addresses, initial_deg, max_speed_deg_s, strict=True)
        }
        self._last = clock()
        self._lock = threading.Lock()
        self._nack: dict[int, int] = {}
        self._silent: set[int] = set()
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self.received: list[Rs485Message] = []
        self.rejected_frames = 0

    # ------------------------------------------------------------------ fault injection
    def inject_fault(self, address: int) -> None:
        """The actuator stops and NACKs position commands until CLEAR_FAULT."""
        with self._lock:
            self.actuators[address].fault = True

    def nack_next(self, address: int, count: int = 1) -> None:
        """NACK the next ``count`` position commands to ``address``."""
        with self._lock:
            self._nack[address] = self._nack.get(address, 0) + count

    def silence(self, address: int, silent: bool = True) -> None:
        """The actuator stops answering (a cut wire)."""
        with self._lock:
            (self._silent.add if silent else self._silent.discard)(address)

    def set_torque(self, address: int, torque_nm: float) -> None:
        """The torque ``address`` reports from now on [N m]."""
        with self._lock:
            self.actuators[address].torque_nm = float(torque_nm)

    def positions_deg(self) -> np.ndarray:
        with self._lock:
            self._advance()
            return np.array([a.position_deg for a in self.actuators.values()])

    # ------------------------------------------------------------------ protocol
    def _advance(self) -> None:
        now = self.clock()
        dt = now - self._last
        self._last = now
        if dt > 0:
            for actuator in self.actuators.values():
                actuator.advance(dt)

    def _state(self, command: int, actuator: EmulatedActuator) -> Rs485Message:
        current = 0.4 + 0.02 * abs(actuator.speed_deg_s)
        return Rs485Message.state_reply(
            command,
            actuator.address,
            current_a=current,
            position_deg=actuator.position_deg,
            speed_deg_s=actuator.speed_deg_s,
            torque_nm=actuator.torque_nm,
        )

    def handle(self, message: Rs485Message) -> list[Rs485Message]:
        """The answers to one message from the host (possibly none)."""
        with self._lock:
            self._advance()
            self.received.append(message)
            actuator = self.actuators.get(message.destination)
            if actuator is None or actuator.address in self._silent:
                return []
            if message.command == GET_ACTUAL_POSITION:
                return [self._state(SEND_ACTUAL_POSITION, actuator)]
            if message.command == CLEAR_FAULT:
                actuator.fault = False
                return [Rs485Message.ack(actuator.address, CLEAR_FAULT)]
            if message.command in (POSITION_COMMAND, POSITION_COMMAND_ALL_VALUES):
                return self._position(message, actuator)
            return []  # a command this emulator does not model: no answer

    def _position(self, message: Rs485Message, actuator: EmulatedActuator) -> list[Rs485Message]:
        target, copy = message.floats[0], message.floats[1]
        refuse = (
            actuator.fault
            or target != copy
            or abs(target - actuator.position_deg) > self.max_jump_deg
            or self._nack.get(actuator.address, 0) > 0
        )
        if refuse:
            if self._nack.get(actuator.address, 0) > 0:
                self._nack[actuator.address] -= 1
            return [Rs485Message.ack(actuator.address, message.command, negative=True)]
        actuator.target_deg = target
        actuator.commands += 1
        if message.command == POSITION_COMMAND:
            return [self._state(POSITION_CURRENT, actuator)]
        return [
            self._state(ALL_VALUES_1, actuator),
            Rs485Message.pack(ALL_VALUES_2, actuator.address, 0x00, (0.0, actuator.position_deg)),
            Rs485Message.pack(
                ALL_VALUES_3, actuator.address, 0x00, (0.3, actuator.position_deg % 360.0)
            ),
        ]

    # ------------------------------------------------------------------ serving
    def serve_once(self, timeout_s: float = 0.01) -> bool:
        """Answer at most one message; False when none arrived in ``timeout_s``."""
        try:
            msg = self.bus.recv(timeout_s)
        except can.CanError:
            return False
        if msg is None:
            return False
        try:
            message = Rs485Message.from_can(msg)
        except FrameError:
            self.rejected_frames += 1
            return True
        for reply in self.handle(message):
            self.bus.send(reply.to_can())
        return True

    def start(self) -> ActuatorSetEmulator:
        """Serve in a background thread until :meth:`stop`."""
        self._running.set()

        def run() -> None:
            while self._running.is_set():
                self.serve_once(0.005)

        self._thread = threading.Thread(target=run, name="rs485-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> ActuatorSetEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
