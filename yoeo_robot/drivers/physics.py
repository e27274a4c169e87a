"""The physics arm: the driver backend on a MuJoCo :class:`~yoeo_robot.sim.physics.PhysicsWorld`.

The same :class:`~yoeo_robot.drivers.base.ArmDriver` and safety layer as every backend, on
the simulated arm of issue #26: each 100 Hz velocity point becomes the world's joint
velocity command for one 10 ms control tick (``set_arm_velocity`` then ``step(0.01)``), so
the firmware-like servos (velocity control inside each joint's torque limit) move the arm,
its fingers and whatever they hold. Like the mock's FIFO, a point lasts one tick: when the
stream stops, the arm is commanded to zero velocity. Readings are the world's: joint angles
[rad], velocities [rad/s] and the actuator torques [N m] (``JointState.torque``, what the
SDK's angular-force call reports on the real arm). The gripper's closure (0 open, 1 closed)
is the fingers' set-point as a fraction of their travel; a force-mode close drives them
closed under their torque limits (the grip force), so they stop on an object and keep
squeezing it.

Time is the driver's simulated clock (:class:`~yoeo_robot.drivers.clock.SimClock`): the world
advances lazily, tick by tick, to the clock's ``now`` on every access, as the mock does. The
world comes from the caller (:func:`open_physics_driver`), with the arm where the caller put
it: connecting does not move it.

Usage::

    world = PhysicsWorld.build(placed=placed, table=TableSpec(), arm_q=q_start)
    with open_physics_driver(world) as arm:
        log = arm.execute(trajectory)
        arm.close_gripper(mode="force")
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from pydantic import Field

from yoeo_robot.drivers.base import N_FINGERS, ArmDriver, JointState
from yoeo_robot.drivers.clock import Clock, SimClock
from yoeo_robot.drivers.config import DriverConfigBase
from yoeo_robot.drivers.safety import FkFn, SafetyLimits

__all__ = ["TICK_S", "PhysicsArm", "PhysicsDriverConfig", "open_physics_driver"]

TICK_S = 0.01  # the arm's control loop


class PhysicsDriverConfig(DriverConfigBase):
    """``type: physics``: the arm of a MuJoCo world (built in code, given a world)."""

    type: Literal["physics"] = "physics"
    # without safety.max_torque_nm, the torque limit is this fraction of the world's actuator
    # limits: the servos saturate at their limit (a blocked arm reports exactly it), so the
    # driver stops the arm before it strains there; None: no torque limit
    torque_limit_fraction: float | None = Field(0.9, gt=0.0, le=1.0)


class PhysicsArm(ArmDriver):
    """The arm of a :class:`~yoeo_robot.sim.physics.PhysicsWorld`; see the module docstring.

    Args:
        config: the driver config (safety, control, gripper sections).
        world: the physics world; the driver owns its stepping while connected.
        limits, clock, home_q: as for every backend; the clock must be simulated.
    """

    backend_name = "physics"
    reports_torque = True

    def __init__(
        self,
        config: PhysicsDriverConfig,
        *,
        world,
        limits: SafetyLimits,
        clock: Clock | None = None,
        home_q: np.ndarray | None = None,
    ) -> None:
        clock = clock or SimClock()
        if not clock.simulated:
            raise ValueError("the physics arm runs on simulated time: pass a SimClock")
        period = world.config.solver.control_period_s
        if abs(period - TICK_S) > 1e-12:
            raise ValueError(f"the world's control period is {period} s; the driver needs 0.01 s")
        if len(world.layout.finger_joints) != N_FINGERS:
            raise ValueError(
                f"the physics arm needs a {N_FINGERS}-finger hand, the world's "
                f"{world.layout.robot} has {len(world.layout.finger_joints)}"
            )
        super().__init__(config, limits=limits, clock=clock, home_q=home_q)
        self.world = world
        self._pending: deque[np.ndarray] = deque()
        self._finger_target = 0.0
        self._next_tick = 0.0
        self._ticks = 0
        self.commands_received = 0
        self.peak_torque_nm = np.zeros(self.n_joints)
        # called after every control tick (a run's timeline recorder samples the world there)
        self.tick_listeners: list[Callable[[], None]] = []

    # ------------------------------------------------------------------ physics
    def _advance(self) -> None:
        now = self.clock.now()
        while self._next_tick <= now + 1e-12:
            self._tick()
            self._next_tick += TICK_S

    def _tick(self) -> None:
        # the point for this tick; none queued means zero velocity (the stream stopped)
        qd = self._pending.popleft() if self._pending else np.zeros(self.n_joints)
        self.world.set_arm_velocity(qd)
        self.world.step(TICK_S)
        self._ticks += 1
        self.peak_torque_nm = np.maximum(self.peak_torque_nm, np.abs(self.world.arm_torque))
        for listener in self.tick_listeners:
            listener()

    def _closure(self) -> np.ndarray:
        travel = self.world.config.hand.travel_rad
        return np.clip(self.world.finger_q / travel, 0.0, 1.0)

    # ------------------------------------------------------------------ primitives
    def _connect(self) -> None:
        self._pending.clear()
        self._next_tick = self.clock.now() + TICK_S

    def _disconnect(self) -> None:
        self._pending.clear()

    def _read_state(self) -> JointState:
        self._advance()
        w = self.world
        # seq counts world ticks: a reading is fresh only when the world moved on
        return JointState(
            t=self.clock.now(),
            q=w.arm_q,
            qd=w.arm_qdot,
            seq=self._ticks,
            fingers=self._closure(),
            torque=w.arm_torque,
            torque_gravity_free=w.arm_gravity_free_torque,
        )

    def _send_velocity(self, qd: np.ndarray) -> np.ndarray:
        self._advance()
        sent = np.clip(np.asarray(qd, float), -self.world.velocity_limit, self.world.velocity_limit)
        self._pending.append(sent)
        self.commands_received += 1
        return sent.copy()

    def _stop(self) -> None:
        self._advance()
        self._pending.clear()
        # zero velocity and hold where measured: a blocked arm stops leaning on what blocks it
        self.world.hold_arm()

    def _send_fingers(self, closure: np.ndarray) -> None:
        self._advance()
        # the world's hand takes one set-point for all fingers
        self._finger_target = float(np.clip(np.mean(closure), 0.0, 1.0))
        self.world.set_fingers(self._finger_target)

    def _send_finger_velocity(self, rate_per_s: np.ndarray) -> None:
        self._advance()
        rate = float(np.mean(rate_per_s))
        if rate == 0.0:
            # the end of a force-mode close: the set-point stays, the fingers keep squeezing
            return
        # force mode: drive toward the far end of the travel; each finger's torque limit (its
        # share of the grip force) is what stops it on an object, and what it then holds with
        self._finger_target = 1.0 if rate > 0 else 0.0
        self.world.set_fingers(self._finger_target)

    def _read_fingers(self) -> np.ndarray:
        self._advance()
        return self._closure()

    def _backend_status(self) -> dict[str, Any]:
        return {
            "simulated_time_s": round(self.world.time_s, 4),
            "torque_nm": np.round(self.world.arm_torque, 3).tolist(),
            "torque_limit_nm": self.world.torque_limit.tolist(),
            "commands_received": self.commands_received,
        }

    # ------------------------------------------------------------------ inspection
    def joint_torques(self) -> np.ndarray:
        """Actuator torque per joint now (n,) [N m]."""
        torque = self.read_state().torque
        assert torque is not None
        return torque


def open_physics_driver(
    world,
    config: PhysicsDriverConfig | None = None,
    *,
    clock: Clock | None = None,
    fk: FkFn | None = None,
    home_q: np.ndarray | None = None,
) -> PhysicsArm:
    """A driver on ``world``'s arm (not yet connected: use ``with ... as arm``).

    Args:
        world: a :class:`~yoeo_robot.sim.physics.PhysicsWorld`; its arm stays where it is.
        config: safety, control and gripper sections (default: the defaults, which are the
            j2n6s300's limits); ``robot`` must be the world's arm.
        clock: a simulated clock (default: a new :class:`SimClock`).
        fk: forward kinematics ``q [rad] -> base_T_tool`` (default: the robot model's).
        home_q: home pose (n,) [rad] (default: ``home_deg``, else the robot model's).
    """
    from yoeo_robot.drivers.factory import _cross_check, load_robot_info

    config = config or PhysicsDriverConfig(robot=world.layout.robot)
    if config.robot != world.layout.robot:
        raise ValueError(
            f"config.robot is {config.robot!r}, the world's arm is {world.layout.robot!r}"
        )
    robot = load_robot_info(config.robot, source=config.source)
    limits = SafetyLimits.from_config(config.safety, fk if fk is not None else robot.fk)
    if limits.max_torque_nm is None and config.torque_limit_fraction is not None:
        torque = config.torque_limit_fraction * np.asarray(world.torque_limit, float)
        limits = dataclasses.replace(limits, max_torque_nm=torque)
    _cross_check(limits, robot, config)
    if home_q is None:
        home_q = (
            np.deg2rad(np.array(config.home_deg, float))
            if config.home_deg is not None
            else robot.home_q
        )
    return PhysicsArm(config, world=world, limits=limits, clock=clock, home_q=home_q)
