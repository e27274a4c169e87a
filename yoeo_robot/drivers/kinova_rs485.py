"""``kinova_rs485``: position streaming to the Gen2 joint actuators over RS-485 (python-can).

Each control cycle sends one position command per actuator (0x10, or 0x14 for the extended
answer) and collects the answers, which carry the actuator's position: they are the next
cycle's feedback, so one exchange per joint per cycle carries both. The velocity command of
the safety layer becomes a position target ``previous target + qd * period`` that never
leads the measured joint by more than ``max_lead_deg``; what was actually sent (after that
and float32 rounding) is returned as a velocity.

The bus is slow: at 115200 baud a 20-byte 8E2 frame takes 2.08 ms, so 6 commands and 6
answers take 25 ms. The control period is therefore the smallest multiple of 10 ms that
keeps the bus load under ``max_bus_load`` (30 ms at 115200 baud); the base class tracks the
100 Hz trajectory at that period. An actuator that does not answer within
``bus.reply_timeout_ms`` (plus the frames' wire time) is a :class:`LinkTimeout`; a NACK is an
:class:`ActuatorNack`. The fingers are not on this channel.

Joint torques: with ``position_command: 0x14`` every answer the driver reads carries the
actuator's torque [N m] in its last float (0x15 to the command, 0x02 to a position query, as
Kinova's RS-485 examples read them), so ``JointState.torque`` is filled in and
``safety.max_torque_nm`` can be checked. The 0x11 answer to 0x10 is documented as position
and current only: with 0x10 no torque is reported and the torque limit is refused.
"""

from __future__ import annotations

import math
import os
import threading
import time
from typing import Any

import can
import numpy as np

from yoeo_robot.drivers.base import ArmDriver, JointState
from yoeo_robot.drivers.clock import Clock
from yoeo_robot.drivers.config import KinovaRs485Config
from yoeo_robot.drivers.errors import ActuatorNack, FeatureUnavailable, LinkLost, LinkTimeout
from yoeo_robot.drivers.rs485 import (
    ACK,
    ALL_VALUES_1,
    ALL_VALUES_2,
    ALL_VALUES_3,
    NACK,
    POSITION_COMMAND,
    POSITION_COMMAND_ALL_VALUES,
    POSITION_CURRENT,
    SEND_ACTUAL_POSITION,
    FrameError,
    Rs485Message,
    Rs485SerialBus,
    frame_time_s,
)
from yoeo_robot.drivers.safety import BASE_CYCLE_S, SafetyLimits
from yoeo_robot.errors import ConfigError

__all__ = ["KinovaRs485Arm", "control_period_for"]


def control_period_for(
    baudrate: int, n_joints: int, replies_per_command: int, max_load: float
) -> float:
    """Smallest multiple of 10 ms that fits one exchange per joint at ``max_load`` [s]."""
    frames = n_joints * (1 + replies_per_command)
    busy = frames * frame_time_s(baudrate) / max_load
    return max(1, math.ceil(busy / BASE_CYCLE_S - 1e-9)) * BASE_CYCLE_S


class KinovaRs485Arm(ArmDriver):
    """Gen2 joint actuators over RS-485; see the module docstring.

    Args:
        bus: an already open python-can bus (tests); default: built from ``config.bus``.
    """

    backend_name = "kinova_rs485"
    has_fingers = False

    def __init__(
        self,
        config: KinovaRs485Config,
        *,
        limits: SafetyLimits,
        clock: Clock | None = None,
        home_q: np.ndarray | None = None,
        bus: can.BusABC | None = None,
    ) -> None:
        super().__init__(config, limits=limits, clock=clock, home_q=home_q)
        self._given_bus = bus
        self._bus: can.BusABC | None = None
        self._logger: can.Listener | None = None
        self._io = threading.RLock()
        self.addresses = list(config.addresses)
        self._offset = np.array(config.angle_offset_deg, float)
        self._command = int(config.position_command)
        self._replies = (
            (POSITION_CURRENT,)
            if self._command == POSITION_COMMAND
            else (ALL_VALUES_1, ALL_VALUES_2, ALL_VALUES_3)
        )
        self.control_period_s = control_period_for(
            config.bus.baudrate, len(self.addresses), len(self._replies), config.max_bus_load
        )
        # the torque comes with 0x15 (and 0x02); not with 0x11 (see the module docstring)
        self.reports_torque = self._command == POSITION_COMMAND_ALL_VALUES
        self._torque_nm = np.zeros(self.n_joints)
        self._target_deg = np.zeros(self.n_joints)
        self._measured_deg = np.zeros(self.n_joints)
        self._speed_deg_s = np.zeros(self.n_joints)
        self._measured_t = 0.0
        self._fresh = False
        self._seq = 0
        self.unexpected_frames = 0

    # ------------------------------------------------------------------ bus
    def _open_bus(self) -> can.BusABC:
        if self._given_bus is not None:
            return self._given_bus
        cfg = self.config.bus
        if cfg.interface == "virtual":
            return can.Bus(interface="virtual", channel=cfg.channel, receive_own_messages=False)
        return Rs485SerialBus(cfg.channel, baudrate=cfg.baudrate)

    def _log(self, msg: can.Message) -> None:
        if self._logger is not None:
            self._logger.on_message_received(msg)

    def _send(self, message: Rs485Message) -> None:
        assert self._bus is not None
        msg = message.to_can()
        try:
            self._bus.send(msg)
        except can.CanError as exc:
            raise LinkLost(f"RS-485 send failed: {exc}") from None
        self._log(msg)

    def _exchange(self, messages: list[Rs485Message], expect: tuple[int, ...]):
        """Send ``messages`` and collect the ``expect`` answers of every destination.

        Returns ``{address: {command: message}}``. Raises ActuatorNack on a NACK and
        LinkTimeout when an actuator is silent past the timeout.
        """
        assert self._bus is not None
        cfg = self.config.bus
        pending = {m.destination: set(expect) for m in messages}
        answers: dict[int, dict[int, Rs485Message]] = {a: {} for a in pending}
        for message in messages:
            self._send(message)
        wire = (len(messages) * (1 + len(expect))) * frame_time_s(cfg.baudrate)
        deadline = time.monotonic() + wire + cfg.reply_timeout_ms / 1000.0
        while any(pending.values()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                missing = sorted(a for a, want in pending.items() if want)
                names = ", ".join(f"0x{a:02x}" for a in missing)
                raise LinkTimeout(
                    f"RS-485: no answer from actuator(s) {names} within "
                    f"{(wire * 1000 + cfg.reply_timeout_ms):.0f} ms"
                )
            try:
                msg = self._bus.recv(remaining)
            except can.CanError as exc:
                raise LinkLost(f"RS-485 receive failed: {exc}") from None
            if msg is None:
                continue
            self._log(msg)
            try:
                reply = Rs485Message.from_can(msg)
            except FrameError:
                self.unexpected_frames += 1
                continue
            want = pending.get(reply.source)
            if reply.command == NACK and want:
                raise ActuatorNack(
                    f"RS-485: actuator 0x{reply.source:02x} answered NACK to "
                    f"0x{reply.words[0]:02x}",
                    address=reply.source,
                    command=reply.words[0],
                )
            if want is None or reply.command not in want:
                self.unexpected_frames += 1
                continue
            want.discard(reply.command)
            answers[reply.source][reply.command] = reply
        return answers

    def _take_positions(self, answers, command: int) -> None:
        now = self.clock.now()
        previous, previous_t = self._measured_deg.copy(), self._measured_t
        for j, address in enumerate(self.addresses):
            reply = answers[address][command]
            self._measured_deg[j] = reply.floats[1] + self._offset[j]
            if command == ALL_VALUES_1:
                self._speed_deg_s[j] = reply.floats[2]
            if command in (ALL_VALUES_1, SEND_ACTUAL_POSITION):
                self._torque_nm[j] = reply.floats[3]
        if command != ALL_VALUES_1:
            dt = now - previous_t
            self._speed_deg_s = (
                (self._measured_deg - previous) / dt
                if previous_t > 0 and dt > 1e-4
                else np.zeros(self.n_joints)
            )
        self._measured_t = now
        self._seq += 1
        self._fresh = True

    # ------------------------------------------------------------------ primitives
    def connect(self) -> None:
        if self.limits.max_torque_nm is not None and not self.reports_torque:
            raise ConfigError(
                f"the kinova_rs485 backend reports joint torques only with position_command "
                f"0x14 (the 0x11 answer to 0x{self._command:02x} carries none), so the torque "
                "limit cannot be checked",
                path=getattr(self.config, "source", None) or "<driver config>",
                field="safety.max_torque_nm",
                hint="set position_command: 0x14, or remove safety.max_torque_nm (null: off)",
            )
        super().connect()

    def _arm_id(self) -> str | None:
        if self._given_bus is not None or self.config.bus.interface != "serial":
            return None  # an in-process bus: no other process can reach these actuators
        return f"kinova_rs485:{os.path.realpath(self.config.bus.channel)}"

    def _connect(self) -> None:
        cfg: KinovaRs485Config = self.config
        with self._io:
            self._bus = self._open_bus()
            if cfg.bus.bus_log:
                self._logger = can.Logger(cfg.bus.bus_log)
            try:
                if cfg.clear_faults_on_connect:
                    self._exchange([Rs485Message.clear_fault(a) for a in self.addresses], (ACK,))
                self._query_positions()
            except BaseException:
                self._close_bus()
                raise
            self._target_deg = self._measured_deg.copy()
            self._speed_deg_s = np.zeros(self.n_joints)

    def _query_positions(self) -> None:
        answers = self._exchange(
            [Rs485Message.get_actual_position(a) for a in self.addresses], (SEND_ACTUAL_POSITION,)
        )
        self._take_positions(answers, SEND_ACTUAL_POSITION)

    def _close_bus(self) -> None:
        if self._logger is not None:
            self._logger.stop()
            self._logger = None
        if self._bus is not None and self._given_bus is None:
            self._bus.shutdown()
        self._bus = None

    def _disconnect(self) -> None:
        with self._io:
            self._close_bus()

    def _read_state(self) -> JointState:
        with self._io:
            if self._bus is None:
                raise LinkLost("RS-485 bus is closed")
            if not self._fresh:
                self._query_positions()
            self._fresh = False
            return JointState(
                t=self._measured_t,
                q=np.deg2rad(self._measured_deg),
                qd=np.deg2rad(self._speed_deg_s),
                seq=self._seq,
                torque=self._torque_nm.copy() if self.reports_torque else None,
            )

    def _send_targets(self, target_deg: np.ndarray) -> np.ndarray:
        """Send one position target per joint (API degrees); returns the float32 values sent."""
        actuator_deg = np.asarray(target_deg, float) - self._offset
        messages = [
            Rs485Message.position_command(a, float(p), command=self._command)
            for a, p in zip(self.addresses, actuator_deg, strict=True)
        ]
        answers = self._exchange(messages, self._replies)
        self._take_positions(answers, self._replies[0])
        sent = np.array([m.floats[0] for m in messages], float) + self._offset
        return sent

    def _send_velocity(self, qd: np.ndarray) -> np.ndarray:
        period = self.control_period_s
        lead = float(self.config.max_lead_deg)
        with self._io:
            if self._bus is None:
                raise LinkLost("RS-485 bus is closed")
            previous = self._target_deg.copy()
            target = previous + np.rad2deg(np.asarray(qd, float)) * period
            target = np.clip(target, self._measured_deg - lead, self._measured_deg + lead)
            sent = self._send_targets(target)
            self._target_deg = sent
        return np.deg2rad(sent - previous) / period

    def _stop(self) -> None:
        with self._io:
            if self._bus is None:
                raise LinkLost("RS-485 bus is closed")
            # hold where the joints are: the position command of zero velocity
            self._target_deg = self._send_targets(self._measured_deg.copy())

    def _clear_fault(self) -> None:
        with self._io:
            self._exchange([Rs485Message.clear_fault(a) for a in self.addresses], (ACK,))

    _NO_FINGERS = (
        "kinova_rs485 drives the six joint actuators only (0x10..0x15); "
        "use the kinova_usb backend for the fingers"
    )

    def _read_fingers(self) -> np.ndarray:
        raise FeatureUnavailable(self._NO_FINGERS)

    def _send_fingers(self, closure: np.ndarray) -> None:
        raise FeatureUnavailable(self._NO_FINGERS)

    def _send_finger_velocity(self, rate_per_s: np.ndarray) -> None:
        raise FeatureUnavailable(self._NO_FINGERS)

    def _backend_status(self) -> dict[str, Any]:
        stats = getattr(self._bus, "stats", None)
        return {
            "addresses": [f"0x{a:02x}" for a in self.addresses],
            "control_period_ms": round(self.control_period_s * 1000.0, 3),
            "position_command": f"0x{self._command:02x}",
            "torque_nm": np.round(self._torque_nm, 3).tolist() if self.reports_torque else None,
            "unexpected_frames": self.unexpected_frames,
            "bus": dict(stats) if stats else {"interface": self.config.bus.interface},
        }
