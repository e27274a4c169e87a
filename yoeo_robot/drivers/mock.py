"""The mock arm: a simulated Kinova Gen2 for dry runs and tests (a feature, not a stand-in).

Modelled like the real arm's 10 ms control loop: velocity points go into a bounded FIFO
(2000 points; a full FIFO rejects or blocks), one point is taken per tick and held for that
tick (an empty FIFO means zero velocity, so the arm stops when the stream stops; a slow
consumer, ``mock.consume_every_ticks``, takes one every N ticks and lets the FIFO fill), and
each
joint follows its target with a first-order lag (time constant about 40 ms) under an
acceleration bound, inside its hard position stops. Feedback is the state at the last tick.
Three fingers follow position targets or streamed closing speeds and stop on an object.

Time is the driver's clock: real time, or a :class:`~yoeo_robot.drivers.clock.SimClock`
(``mock.simulated_clock: true``) for faster-than-real-time runs. The physics advance lazily
to the clock's ``now`` on every access, tick by tick, so both are exact.

Fault injection (``mock.faults``): the link drops after k commands, the feedback stalls
after k reads (the read blocks, then returns stale data), or a joint reports an error after
k commands.

On the real clock the mock stands in for an arm in wall time and takes the same per-arm
lock as a real one (:mod:`yoeo_robot.drivers.lock`), named by ``mock.serial``: two processes
cannot drive "one" mock arm either. On a simulated clock its time is private to the process
and it takes no lock.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

import numpy as np

from yoeo_robot.drivers.base import N_FINGERS, ArmDriver, JointState
from yoeo_robot.drivers.clock import Clock, RealClock, SimClock
from yoeo_robot.drivers.config import MockDriverConfig
from yoeo_robot.drivers.errors import FifoFull, LinkLost
from yoeo_robot.drivers.safety import SafetyLimits

__all__ = ["TICK_S", "MockArm"]

TICK_S = 0.01  # the arm's control loop
_SUBSTEPS = 10  # 1 ms integration inside a tick


class MockArm(ArmDriver):
    """Simulated arm; see the module docstring. ``received`` keeps every command it got."""

    backend_name = "mock"
    senses_grasp = False  # its fingers meet nothing: every force close closes fully

    def __init__(
        self,
        config: MockDriverConfig,
        *,
        limits: SafetyLimits,
        clock: Clock | None = None,
        home_q: np.ndarray | None = None,
    ) -> None:
        if clock is None:
            clock = SimClock() if config.mock.simulated_clock else RealClock()
        super().__init__(config, limits=limits, clock=clock, home_q=home_q)
        self.sim = config.mock
        self._io = threading.RLock()
        n = self.n_joints
        self._rng = np.random.default_rng(self.sim.seed)
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._target = np.zeros(n)
        self._fifo: deque[np.ndarray] = deque()
        self._hold_ticks = 0  # ticks the current point is still held (slow consumer)
        self.serial = config.mock.serial
        self._fingers = np.zeros(N_FINGERS)
        self._finger_target = np.zeros(N_FINGERS)
        self._finger_rate: np.ndarray | None = None
        self._finger_rate_ticks = 0
        self._next_tick = 0.0
        self._seq = 0
        self._reads = 0
        self._link_up = False
        self._stalled = False
        self._stale: JointState | None = None
        self._joint_fault: str | None = None
        self.commands_received = 0
        self.erase_count = 0
        self.received: list[tuple[float, np.ndarray]] = []
        self.stop_times: list[float] = []
        self.max_fifo_depth = 0
        # the extremes the simulated joints ever reached [rad] (dry-run reports, tests)
        self.q_min_seen = np.full(n, np.inf)
        self.q_max_seen = np.full(n, -np.inf)

    # ------------------------------------------------------------------ physics
    def _advance(self) -> None:
        now = self.clock.now()
        while self._next_tick <= now + 1e-12:
            self._tick()
            self._next_tick += TICK_S

    def _tick(self) -> None:
        h = TICK_S / _SUBSTEPS
        tau = self.sim.time_constant_s
        a_max = np.deg2rad(self.sim.actuator_accel_deg_s2)
        lower, upper = self.limits.lower, self.limits.upper
        braked = self._braked_mask()
        for _ in range(_SUBSTEPS):
            dv = (self._target - self._qd) * (h / tau)
            dv = np.clip(dv, -a_max * h, a_max * h)
            self._qd = self._qd + dv
            self._qd[braked] = 0.0
            self._q = self._q + self._qd * h
            hit = (self._q < lower) | (self._q > upper)
            if hit.any():
                self._q = np.clip(self._q, lower, upper)
                self._qd[hit] = 0.0
        self.q_min_seen = np.minimum(self.q_min_seen, self._q)
        self.q_max_seen = np.maximum(self.q_max_seen, self._q)
        # the point for the next tick(s): one per consume_every_ticks ticks; an empty FIFO
        # means zero velocity
        if self._hold_ticks > 0:
            self._hold_ticks -= 1
        else:
            self._target = self._fifo.popleft() if self._fifo else np.zeros(self.n_joints)
            self._hold_ticks = self.sim.consume_every_ticks - 1
        self._finger_tick()

    def _braked_mask(self) -> np.ndarray:
        mask = np.zeros(self.n_joints, bool)
        if self._joint_fault is not None:
            mask[self.sim.faults.joint_error_joint - 1] = True
        return mask

    def _finger_tick(self) -> None:
        limit = 1.0 if self.sim.object_closure is None else self.sim.object_closure
        if self._finger_rate is not None and self._finger_rate_ticks > 0:
            self._fingers = self._fingers + self._finger_rate * TICK_S
            self._finger_rate_ticks -= 1
        else:
            self._finger_rate = None
            step = self.sim.finger_speed_per_s * TICK_S
            self._fingers = self._fingers + np.clip(
                self._finger_target - self._fingers, -step, step
            )
        self._fingers = np.clip(self._fingers, 0.0, limit)

    # ------------------------------------------------------------------ primitives
    def _connect(self) -> None:
        with self._io:
            if self.sim.initial_deg is not None:
                self._q = np.deg2rad(np.array(self.sim.initial_deg, float))
            elif self.home_q is not None:
                self._q = self.home_q.copy()
            self._qd = np.zeros(self.n_joints)
            self._target = np.zeros(self.n_joints)
            self._fifo.clear()
            self._hold_ticks = 0
            self._next_tick = self.clock.now() + TICK_S
            self._link_up = True

    def _disconnect(self) -> None:
        with self._io:
            self._link_up = False

    def _arm_id(self) -> str | None:
        return None if self.clock.simulated else f"mock:{self.serial}"

    def _require_link(self) -> None:
        if not self._link_up:
            raise LinkLost("mock arm: link lost (USB unplugged)")

    def _read_state(self) -> JointState:
        faults = self.sim.faults
        with self._io:
            self._require_link()
            self._reads += 1
            stall_now = (
                not self._stalled
                and faults.stall_feedback_after_reads is not None
                and self._reads > faults.stall_feedback_after_reads
            )
            if self._stalled and self._stale is not None:
                return self._stale
        if stall_now:
            # the read blocks (outside the lock, so a stop can still get through) ...
            self.clock.sleep(faults.stall_feedback_s)
            with self._io:
                self._stalled = True
                if self._stale is None:
                    self._stale = self._measure()
                return self._stale  # ... and then returns stale data from then on
        with self._io:
            state = self._measure()
            self._stale = state
            return state

    def _measure(self) -> JointState:
        self._advance()
        self._seq += 1
        q = self._q.copy()
        if self.sim.position_noise_deg > 0:
            q += self._rng.normal(0.0, np.deg2rad(self.sim.position_noise_deg), q.shape)
        return JointState(
            t=self.clock.now(),
            q=q,
            qd=self._qd.copy(),
            seq=self._seq,
            fingers=self._fingers.copy(),
            fault=self._joint_fault,
        )

    def _send_velocity(self, qd: np.ndarray) -> np.ndarray:
        faults = self.sim.faults
        with self._io:
            self._require_link()
            if (
                faults.disconnect_after_commands is not None
                and self.commands_received >= faults.disconnect_after_commands
            ):
                self._link_up = False
                raise LinkLost(
                    f"mock arm: link lost after {self.commands_received} commands (injected)"
                )
            self._advance()
            while len(self._fifo) >= self.sim.fifo_size:
                if self.sim.fifo_policy == "reject":
                    raise FifoFull(
                        f"mock arm: trajectory FIFO full ({self.sim.fifo_size} points); "
                        "point rejected (commands sent faster than the 100 Hz loop)"
                    )
                self.clock.sleep(TICK_S)
                self._advance()
            sent = np.array(qd, dtype=float, copy=True)
            self._fifo.append(sent)
            self.max_fifo_depth = max(self.max_fifo_depth, len(self._fifo))
            self.commands_received += 1
            self.received.append((self.clock.now(), sent.copy()))
            if (
                faults.joint_error_after_commands is not None
                and self.commands_received > faults.joint_error_after_commands
                and self._joint_fault is None
            ):
                self._joint_fault = f"joint {faults.joint_error_joint} error (injected)"
            return sent

    def _stop(self) -> None:
        with self._io:
            self._require_link()
            self._advance()
            zero = np.zeros(self.n_joints)
            self._fifo.append(zero)  # the zero-velocity point ...
            self.received.append((self.clock.now(), zero.copy()))
            self._fifo.clear()  # ... then EraseAllTrajectories drops the queue
            self._target = zero.copy()
            self._hold_ticks = 0
            self.erase_count += 1
            self.stop_times.append(self.clock.now())
            self._finger_rate = None
            self._finger_target = self._fingers.copy()

    def _send_fingers(self, closure: np.ndarray) -> None:
        with self._io:
            self._require_link()
            self._advance()
            self._finger_rate = None
            self._finger_target = np.clip(np.asarray(closure, float), 0.0, 1.0)

    def _send_finger_velocity(self, rate_per_s: np.ndarray) -> None:
        with self._io:
            self._require_link()
            self._advance()
            self._finger_rate = np.asarray(rate_per_s, float).copy()
            self._finger_rate_ticks = 2  # like a velocity point: valid for the next tick
            self._finger_target = self._fingers.copy()

    def _read_fingers(self) -> np.ndarray:
        with self._io:
            self._require_link()
            self._advance()
            return self._fingers.copy()

    def _clear_fault(self) -> None:
        with self._io:
            self._joint_fault = None

    def _backend_status(self) -> dict[str, Any]:
        with self._io:
            return {
                "fifo_depth": len(self._fifo),
                "fifo_size": self.sim.fifo_size,
                "serial": self.serial,
                "commands_received": self.commands_received,
                "simulated_clock": self.clock.simulated,
            }

    # ------------------------------------------------------------------ inspection
    @property
    def fifo_depth(self) -> int:
        """Points waiting in the simulated FIFO."""
        with self._io:
            self._advance()
            return len(self._fifo)

    def received_array(self) -> tuple[np.ndarray, np.ndarray]:
        """Every velocity point the arm received: times (K,) [s] and values (K, n) [rad/s]."""
        with self._io:
            if not self.received:
                return np.zeros(0), np.zeros((0, self.n_joints))
            t = np.array([r[0] for r in self.received])
            v = np.array([r[1] for r in self.received])
            return t, v

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The simulated joint position and velocity (n,) now, bypassing faults [rad, rad/s]."""
        with self._io:
            self._advance()
            return self._q.copy(), self._qd.copy()
