"""``kinova_usb``: a Kinova Gen2 arm through Kinova's USB SDK library (ctypes).

Connect: InitAPI, GetDevices, SetActiveDevice (by serial), StartControlAPI,
SetAngularControl, EraseAllTrajectories (and InitFingers if configured). Motion: one
ANGULAR_VELOCITY point per 10 ms cycle through SendAdvanceTrajectory (degrees per second at
this boundary, radians everywhere else). Feedback: GetAngularPosition and
GetAngularVelocity, the latter multiplied by 2 because the firmware reports half the true
joint speed, and, while the joint-torque limit is on, GetAngularForce. Stop: a zero-velocity
point, then EraseAllTrajectories (with a full FIFO the queue is erased first to make room
for the zero point). Close: StopControlAPI, CloseAPI. Every return code is checked and
raised as a typed error.

Joint torques: ``JointState.torque`` is GetAngularForce, each actuator's measured torque
[N m] with the gravity load in it, and ``safety.max_torque_nm`` is checked against it. Not
GetAngularForceGravityFree (the same minus the firmware's gravity model), because what
strains an actuator and its gearbox is the total torque; because the physics backend
reports the same total (``PhysicsWorld.arm_torque``), so one limit means the same on the
simulated and the real arm; and because the total does not depend on the firmware's
gravity and payload parameters being set right. The price: the limit must leave room for
the gravity load in the task's poses (largest on joints 2 and 3 with the arm stretched
out); ``arm status`` shows the torques (``extra.torque_nm``) to choose it from.

GetAngularForceGravityFree is read as well, in every cycle of a compliant motion or a
guarded reach only (``JointState.torque_gravity_free``): the share of the torque that
contacts ask for, from which the driver estimates the force on the tool
(:mod:`yoeo_robot.drivers.compliance`). It rests on the firmware's gravity and payload
parameters (set them for the hand that is mounted); the contact guard compares the force
with its value at the reach's start, so a steady error there does not trip it. Its latency
on a real arm is not measured here.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from yoeo_robot.drivers.base import N_FINGERS, ArmDriver, JointState
from yoeo_robot.drivers.clock import Clock
from yoeo_robot.drivers.config import KinovaUsbConfig
from yoeo_robot.drivers.errors import DriverFault, FifoFull
from yoeo_robot.drivers.kinova_sdk import (
    ANGULAR_POSITION,
    ANGULAR_VELOCITY,
    HAND_NOMOVEMENT,
    POSITION_MODE,
    VELOCITY_MODE,
    FingersPosition,
    KinovaSdk,
    TrajectoryPoint,
    angular_info,
    angular_values,
    fingers_values,
    load_sdk,
)
from yoeo_robot.drivers.safety import SafetyLimits
from yoeo_robot.errors import ConfigError

__all__ = ["VELOCITY_REPORT_FACTOR", "KinovaUsbArm", "velocity_point"]

# GetAngularVelocity reports half the true joint speed (both official drivers multiply by 2)
VELOCITY_REPORT_FACTOR = 2.0


def velocity_point(qd_deg_s, fingers=None, hand_mode: int = HAND_NOMOVEMENT) -> TrajectoryPoint:
    """An ANGULAR_VELOCITY trajectory point (deg/s); limitations off."""
    point = TrajectoryPoint()
    point.Position.Type = ANGULAR_VELOCITY
    point.Position.Delay = 0.0
    point.Position.Actuators = angular_info(qd_deg_s)
    point.Position.HandMode = hand_mode
    if fingers is not None:
        point.Position.Fingers = FingersPosition(*[float(f) for f in fingers])
    point.LimitationsActive = 0
    point.SynchroType = 0
    return point


class KinovaUsbArm(ArmDriver):
    """Kinova Gen2 on USB; see the module docstring."""

    backend_name = "kinova_usb"
    reports_torque = True  # GetAngularForce; read in the loop only while the limit is on

    def __init__(
        self,
        config: KinovaUsbConfig,
        *,
        limits: SafetyLimits,
        clock: Clock | None = None,
        home_q: np.ndarray | None = None,
    ) -> None:
        super().__init__(config, limits=limits, clock=clock, home_q=home_q)
        self._io = threading.RLock()
        self._sdk: KinovaSdk | None = None
        self.serial: str | None = None
        self._seq = 0

    # ------------------------------------------------------------------ lifecycle
    def _connect(self) -> None:
        cfg: KinovaUsbConfig = self.config
        lib = load_sdk(cfg.library_path, config_path=cfg.source)
        sdk = KinovaSdk(lib)
        with self._io:
            sdk.call("InitAPI")
            try:
                device = self._choose_device(sdk)
                # one process per arm: locked before this one takes control of it
                self._lock_arm(f"kinova_usb:{device.SerialNumber.decode(errors='replace')}")
                sdk.call("SetActiveDevice", device)
                sdk.call("StartControlAPI")
                sdk.call("SetAngularControl")
                sdk.call("EraseAllTrajectories")
                if cfg.init_fingers_on_connect:
                    sdk.call("InitFingers")
            except BaseException:
                lib.CloseAPI()  # best effort: the first error is the one to report
                raise
            self._sdk = sdk
            self.serial = device.SerialNumber.decode(errors="replace")

    def _choose_device(self, sdk: KinovaSdk):
        cfg: KinovaUsbConfig = self.config
        devices = sdk.devices()
        serials = [d.SerialNumber.decode(errors="replace") for d in devices]
        where = cfg.source or "<driver config>"
        if not devices:
            raise DriverFault(
                "no Kinova arm found on USB (GetDevices returned 0 devices)",
                hint="check the cable and power, and install drivers/99-kinova-gen2.rules",
            )
        if cfg.serial is None:
            if len(devices) > 1:
                raise ConfigError(
                    f"{len(devices)} arms on USB; choose one (serials: {', '.join(serials)})",
                    path=where,
                    field="serial",
                )
            return devices[0]
        for device, serial in zip(devices, serials, strict=True):
            if serial == cfg.serial:
                return device
        raise ConfigError(
            f"no arm with serial {cfg.serial!r} on USB (found: {', '.join(serials)})",
            path=where,
            field="serial",
        )

    def _disconnect(self) -> None:
        with self._io:
            sdk, self._sdk = self._sdk, None
            if sdk is None:
                return
            errors: list[BaseException] = []
            for name in ("StopControlAPI", "CloseAPI"):
                try:
                    sdk.call(name)
                except DriverFault as exc:
                    errors.append(exc)
            if errors:
                raise errors[0]

    def _require_sdk(self) -> KinovaSdk:
        if self._sdk is None:
            raise DriverFault("Kinova SDK is not initialised (the arm was closed)")
        return self._sdk

    # ------------------------------------------------------------------ primitives
    def _read_state(self) -> JointState:
        n = self.n_joints
        # The torque is one more SDK call, one more request and answer over USB to the arm's
        # base, in every 10 ms cycle. Its latency is not published and was not measured on
        # a real arm here; if the three reads make the loop late, the log's lateness shows
        # it and the stall checks stop the arm. Only the torque limit reads the torque in
        # the loop, so with the limit off the call is skipped.
        read_torque = self.limits.max_torque_nm is not None
        with self._io:
            sdk = self._require_sdk()
            position = sdk.angular("GetAngularPosition")
            velocity = sdk.angular("GetAngularVelocity")
            force = sdk.angular("GetAngularForce") if read_torque else None
            # a compliant motion or a guarded reach reads the external share as well
            free = sdk.angular("GetAngularForceGravityFree") if self.force_reads else None
            self._seq += 1
            seq = self._seq
        q = np.deg2rad(np.array(angular_values(position.Actuators, n)))
        qd = VELOCITY_REPORT_FACTOR * np.deg2rad(np.array(angular_values(velocity.Actuators, n)))
        fingers = np.array(fingers_values(position.Fingers)) / self.config.finger_max
        torque = None if force is None else np.array(angular_values(force.Actuators, n))
        gravity_free = None if free is None else np.array(angular_values(free.Actuators, n))
        return JointState(
            t=self.clock.now(),
            q=q,
            qd=qd,
            seq=seq,
            fingers=fingers,
            torque=torque,
            torque_gravity_free=gravity_free,
        )

    def joint_torques(self) -> np.ndarray:
        """Actuator torque per joint now (n,) [N m]: GetAngularForce, gravity load included
        (read on demand, whether the torque limit is on or not)."""
        self._require_connected()
        with self._io:
            force = self._require_sdk().angular("GetAngularForce")
        return np.array(angular_values(force.Actuators, self.n_joints))

    def _send_velocity(self, qd: np.ndarray) -> np.ndarray:
        qd_deg = np.rad2deg(np.asarray(qd, float))
        point = velocity_point(qd_deg)
        with self._io:
            self._require_sdk().call("SendAdvanceTrajectory", point)
        sent_deg = np.array(angular_values(point.Position.Actuators, self.n_joints))
        return np.deg2rad(sent_deg)  # the float32 values that went out

    def _stop(self) -> None:
        zero = velocity_point(np.zeros(self.n_joints))
        with self._io:
            sdk = self._require_sdk()
            first: BaseException | None = None
            try:
                sdk.call("SendAdvanceTrajectory", zero)
            except FifoFull:
                # no room for the zero point: empty the queue first, then send it
                sdk.call("EraseAllTrajectories")
                try:
                    sdk.call("SendAdvanceTrajectory", zero)
                except DriverFault as exc:
                    first = exc
            except DriverFault as exc:
                first = exc
            try:
                sdk.call("EraseAllTrajectories")
            except DriverFault as exc:
                first = first or exc
            if first is not None:
                raise first

    def _send_fingers(self, closure: np.ndarray) -> None:
        target = np.clip(np.asarray(closure, float), 0.0, 1.0) * self.config.finger_max
        with self._io:
            sdk = self._require_sdk()
            # hold the joints where they are commanded (GetAngularPosition would let them sag)
            command = sdk.angular("GetAngularCommand")
            point = TrajectoryPoint()
            point.Position.Type = ANGULAR_POSITION
            point.Position.Actuators = command.Actuators
            point.Position.HandMode = POSITION_MODE
            point.Position.Fingers = FingersPosition(*[float(f) for f in target])
            sdk.call("SendAdvanceTrajectory", point)

    def _send_finger_velocity(self, rate_per_s: np.ndarray) -> None:
        rate = np.asarray(rate_per_s, float) * self.config.finger_max
        point = velocity_point(np.zeros(self.n_joints), rate, hand_mode=VELOCITY_MODE)
        with self._io:
            self._require_sdk().call("SendAdvanceTrajectory", point)

    def _read_fingers(self) -> np.ndarray:
        with self._io:
            position = self._require_sdk().angular("GetAngularPosition")
        return np.array(fingers_values(position.Fingers)) / self.config.finger_max

    def _firmware_home(self) -> bool:
        with self._io:
            self._require_sdk().call("MoveHome")
        self._wait_still(float(self.config.home_timeout_s))
        return True

    def _wait_still(self, timeout_s: float) -> None:
        """Wait until the arm has moved and come to rest (MoveHome runs on the arm)."""
        start = self.clock.now()
        still_since: float | None = None
        while self.clock.now() - start < timeout_s:
            self.clock.sleep(0.05)
            state = self._read_state()
            if np.all(np.abs(state.qd) < np.deg2rad(0.2)):
                still_since = still_since if still_since is not None else self.clock.now()
                if self.clock.now() - still_since >= 0.5:
                    return
            else:
                still_since = None
        raise DriverFault(f"MoveHome did not finish within {timeout_s:.0f} s")

    def _backend_status(self) -> dict[str, Any]:
        with self._io:
            fifo = self._require_sdk().fifo()
            torque = self.joint_torques()
        limit = self.limits.max_torque_nm
        return {
            "serial": self.serial,
            "fifo_depth": int(fifo.TrajectoryCount),
            "fifo_size": int(fifo.MaxSize),
            "fingers": N_FINGERS,
            "torque_nm": np.round(torque, 3).tolist(),
            "torque_limit_nm": None if limit is None else np.asarray(limit, float).tolist(),
        }
