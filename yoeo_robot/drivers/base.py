"""The arm driver interface and the safety layer that no backend or caller can skip.

A backend (mock, kinova_usb, kinova_rs485) implements only low-level primitives:
``_connect``, ``_disconnect``, ``_read_state``, ``_send_velocity``, ``_stop`` and,
when it has fingers, ``_send_fingers`` / ``_send_finger_velocity`` / ``_read_fingers``.
The public methods of :class:`ArmDriver` are the only path to them, and they always apply
:mod:`yoeo_robot.drivers.safety`: a trajectory is checked before anything is sent (a typed
refusal, exit 4), every command is clipped, a watchdog stops the arm when commands stop
arriving, and SIGINT, SIGTERM, SIGHUP or any exception during motion stops the arm before it
propagates (:mod:`yoeo_robot.drivers.signals`). After every stop that ends a motion early the
driver reads the arm until it is at rest (or a timeout) and logs those readings: "arm
stopped" is measured, not assumed. One process at a time drives an arm: ``connect`` takes
the arm's lock (:mod:`yoeo_robot.drivers.lock`) and ``close`` releases it.

Joint values are Kinova API angles in radians (velocities rad/s) everywhere in this API;
the backends convert to degrees at the Kinova boundary only.

Usage::

    with open_driver("drivers/mock.yaml") as arm:
        log = arm.execute(trajectory)      # JointTrajectory at 100 Hz
        arm.close_gripper(mode="force")
"""

from __future__ import annotations

import signal
import threading
from abc import ABC, abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from yoeo_robot.drivers import signals
from yoeo_robot.drivers.clock import Clock, PeriodicHandle, RealClock
from yoeo_robot.drivers.errors import (
    DeviceNotConnected,
    DriverFault,
    FeatureUnavailable,
    FifoFull,
    MotionFault,
    StopNotConfirmed,
)
from yoeo_robot.drivers.lock import ArmLock
from yoeo_robot.drivers.log import (
    PHASE_SETTLE,
    PHASE_STOP,
    PHASE_TRACK,
    ExecutionLog,
    LogBuilder,
)
from yoeo_robot.drivers.motion import nearest_equivalent, plan_joint_move
from yoeo_robot.drivers.safety import (
    BASE_CYCLE_S,
    SafetyLimits,
    check_trajectory,
    clip_velocity,
    tool_position,
)
from yoeo_robot.errors import ConfigError, Interrupted
from yoeo_robot.trajectory import JointTrajectory

__all__ = [
    "ArmDriver",
    "ArmStatus",
    "GripperState",
    "JointState",
    "RestCheck",
    "Watchdog",
]

N_FINGERS = 3
_STALE_CYCLES = 5  # feedback that does not change for this many cycles is a fault


@dataclass(frozen=True)
class JointState:
    """One measurement of the arm.

    Attributes:
        t: clock time of the measurement [s].
        q: joint positions (n,) [rad] (Kinova API angles).
        qd: joint velocities (n,) [rad/s] (true values: the x2 fix is applied).
        seq: increases with every fresh measurement; a repeated seq means stale feedback.
        fingers: finger closure (3,) in [0, 1] (0 open), or None without fingers.
        fault: the arm's own fault report (e.g. ``joint 2 error``), None when healthy.
        torque: actuator torque per joint (n,) [N m] (Kinova's angular force), or None when
            the backend does not report it.
        torque_gravity_free: the same less the arm's own gravity load (n,) [N m] (Kinova's
            gravity-free angular force: what the world's contacts ask of the actuators), or
            None; an execute with compliance needs it.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    seq: int
    fingers: np.ndarray | None = None
    fault: str | None = None
    torque: np.ndarray | None = None
    torque_gravity_free: np.ndarray | None = None


@dataclass(frozen=True)
class GripperState:
    """Fingers after a gripper command.

    Attributes:
        closure: finger closure (3,) in [0, 1] (0 open, 1 closed).
        contact: the fingers stopped before their target (they hold something).
        mode: ``position`` or ``force`` (or ``read``).
    """

    closure: np.ndarray
    contact: bool
    mode: str


@dataclass(frozen=True)
class ArmStatus:
    """Snapshot for ``yoeo-robot arm status``.

    Attributes:
        backend: driver type (``mock``, ``kinova_usb``, ``kinova_rs485``).
        connected: whether the link is open.
        q_rad, qd_rad_s: joint state (n,).
        tool_position_m: tool centre in the base frame (3,) [m], None without fk.
        fingers: finger closure (3,) or None.
        fault: latched fault text, None when healthy.
        moving: any joint faster than 0.5 deg/s.
        extra: backend details (FIFO depth, serial number, bus statistics ...).
    """

    backend: str
    connected: bool
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    tool_position_m: np.ndarray | None
    fingers: np.ndarray | None
    fault: str | None
    moving: bool
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain values, angles also in degrees for people."""
        return {
            "backend": self.backend,
            "connected": self.connected,
            "q_rad": self.q_rad.tolist(),
            "q_deg": np.rad2deg(self.q_rad).round(3).tolist(),
            "qd_rad_s": self.qd_rad_s.tolist(),
            "tool_position_m": None
            if self.tool_position_m is None
            else self.tool_position_m.round(5).tolist(),
            "fingers": None if self.fingers is None else self.fingers.round(4).tolist(),
            "fault": self.fault,
            "moving": self.moving,
            "extra": self.extra,
        }


@dataclass(frozen=True)
class RestCheck:
    """What the readings after a stop found: is the arm at rest?

    Attributes:
        at_rest: True when a fresh reading had every joint below ``threshold_rad_s``; False
            when the arm still moved at the timeout; None when no fresh reading came (the
            link or the feedback is gone).
        max_speed_rad_s: the fastest joint speed in the last fresh reading [rad/s] (nan
            without one).
        joint: 0-based index of that joint (None without a reading).
        after_s: time from the stop to the last fresh reading [s].
        readings: fresh readings taken.
        threshold_rad_s: the speed under which a joint counts as at rest [rad/s].
        timeout_s: how long the driver waited at most [s].
        stop_failure: why the stop sequence could not be sent, None when it went out.
        problem: why the arm could not be read, None when it could.
    """

    at_rest: bool | None
    max_speed_rad_s: float
    joint: int | None
    after_s: float
    readings: int
    threshold_rad_s: float
    timeout_s: float
    stop_failure: str | None = None
    problem: str | None = None

    @property
    def confirmed(self) -> bool:
        """The stop went out and the arm was measured at rest."""
        return self.stop_failure is None and self.at_rest is True

    def describe(self) -> str:
        """One phrase for people: ``arm stopped: at rest 0.21 s after the stop ...``."""
        limit = f"{np.rad2deg(self.threshold_rad_s):.1f} deg/s"
        sent = ""
        if self.stop_failure is not None:
            sent = f"the stop could not be sent ({self.stop_failure}); "
        if self.at_rest is True:
            rest = (
                f"at rest {self.after_s:.2f} s after the stop (every joint below {limit}, "
                f"fastest {np.rad2deg(self.max_speed_rad_s):.2f} deg/s)"
            )
            return ("arm stopped: " if self.stop_failure is None else sent + "but measured ") + rest
        if self.at_rest is False:
            assert self.joint is not None
            return (
                f"{sent}the arm may still be moving: joint {self.joint + 1} at "
                f"{np.rad2deg(self.max_speed_rad_s):.2f} deg/s {self.after_s:.2f} s after the "
                f"stop (at rest means every joint below {limit})"
            )
        return f"{sent}the arm may still be moving: {self.problem}"

    def to_dict(self) -> dict[str, Any]:
        """Plain values (degrees for people) for the execution log and the run record."""
        speed = self.max_speed_rad_s
        speed_deg = round(float(np.rad2deg(speed)), 4) if np.isfinite(speed) else None
        return {
            "at_rest": self.at_rest,
            "confirmed": self.confirmed,
            "max_speed_deg_s": speed_deg,
            "joint": None if self.joint is None else self.joint + 1,
            "after_s": round(self.after_s, 4),
            "readings": self.readings,
            "threshold_deg_s": round(float(np.rad2deg(self.threshold_rad_s)), 4),
            "timeout_s": self.timeout_s,
            "stop_failure": self.stop_failure,
            "problem": self.problem,
            "message": self.describe(),
        }


# what a user must do when the driver cannot confirm the arm stopped
CHECK_THE_ARM = (
    "look at the arm now and press its emergency stop if it moves; check its cable and power, "
    "then reconnect (and clear the fault) before moving it again"
)


class Watchdog:
    """Stops the arm when no fresh command arrives within ``timeout_s`` during motion.

    Armed by every non-zero command and re-armed by the next one; a zero command or a stop
    disarms it. Checked every ``timeout_s / 10`` by the clock's periodic callback (a thread
    with the real clock, simulated time with :class:`~yoeo_robot.drivers.clock.SimClock`).
    """

    def __init__(self, clock: Clock, timeout_s: float, on_expire) -> None:
        self.clock = clock
        self.timeout_s = timeout_s
        self._on_expire = on_expire
        self._lock = threading.Lock()
        self._armed = False
        self._last_kick = 0.0
        self._last_check: float | None = None
        self._pause_s = 0.0  # the last long gap between two checks, and when it ended
        self._pause_end = -np.inf
        self._handle: PeriodicHandle | None = None
        self.expired_count = 0

    def start(self) -> None:
        if self._handle is None:
            self._handle = self.clock.every(max(self.timeout_s / 10.0, 0.001), self.check)

    def stop(self) -> None:
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None
        self.disarm()

    def kick(self, now: float, *, moving: bool) -> None:
        with self._lock:
            self._last_kick = now
            self._armed = moving

    def disarm(self) -> None:
        with self._lock:
            self._armed = False

    @property
    def armed(self) -> bool:
        return self._armed

    def paused_s(self, now: float, within_s: float) -> float:
        """The longest the periodic check did not run, now or in a gap that ended within
        the last ``within_s`` [s]: after the whole process was paused, whichever thread
        wakes first, the others can still tell (the check may have run again already)."""
        with self._lock:
            recent = self._pause_s if now - self._pause_end <= within_s else 0.0
            current = 0.0 if self._last_check is None else max(0.0, now - self._last_check)
            return max(recent, current)

    def check(self, now: float) -> None:
        """Fire ``on_expire(gap_s, unchecked_s)`` when armed and no kick came for longer than
        the timeout; ``unchecked_s`` is how long this check itself did not run (a long one
        means no thread of the process ran: the process stalled)."""
        with self._lock:
            unchecked = 0.0 if self._last_check is None else now - self._last_check
            self._last_check = now
            if unchecked > self.timeout_s / 2:
                self._pause_s, self._pause_end = unchecked, now
            gap = now - self._last_kick
            fire = self._armed and gap > self.timeout_s
            if fire:
                self._armed = False
                self.expired_count += 1
        if fire:
            self._on_expire(gap, unchecked)


class _Stop(Exception):
    """Internal: leave the control loop for a safety reason."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass
class _Cursor:
    """Internal: where a motion is (for the rows logged after a stop)."""

    log: LogBuilder | None
    tau: float = 0.0
    sample: int = 0
    q_plan: np.ndarray | None = None
    cycles: int = 0
    cycle_start: float = 0.0


FULLY_CLOSED = 0.999
"""A finger closure at or above this is fully closed: a force close ends there, and a finger
that got there met nothing."""


class ArmDriver(ABC):
    """A Kinova Gen2 arm behind one small interface, with the safety layer built in.

    Args:
        config: the validated driver config (:mod:`yoeo_robot.drivers.config`).
        limits: safety limits in SI units (from the config, fk from the robot model).
        clock: time source; real by default, simulated for faster-than-real-time tests.
        home_q: the home pose (n,) [rad].
    """

    backend_name: ClassVar[str] = "base"
    has_fingers: ClassVar[bool] = True
    reports_torque: ClassVar[bool] = False  # JointState.torque is filled in
    # a force close that stops short of closed is a part in the hand (GripperState.contact),
    # so one that closes fully closed on nothing
    senses_grasp: ClassVar[bool] = True

    def __init__(
        self,
        config: Any,
        *,
        limits: SafetyLimits,
        clock: Clock | None = None,
        home_q: np.ndarray | None = None,
    ) -> None:
        self.config = config
        self.limits = limits
        self.clock: Clock = clock or RealClock()
        self.n_joints = limits.n_joints
        self.home_q = None if home_q is None else np.asarray(home_q, float)
        self.continuous = ~limits.bounded
        self.control_period_s = BASE_CYCLE_S
        self.kp_per_s = float(config.control.kp_per_s)
        self.last_rest_wait_s = 0.0
        """How long the last :meth:`execute` waited for the arm to come to rest [s]."""
        self._connected = False
        self._send_lock = threading.RLock()
        self._stop_requested = threading.Event()
        self._fault: str | None = None
        self._fault_reason: str | None = None
        self._signal: int | None = None  # a stop signal not yet reported
        self._defer_depth = 0  # > 0: in motion or a stop sequence, signals only recorded
        self._signals_routed = False
        self._arm_lock: ArmLock | None = None
        self._busy_step: tuple[str, float] | None = None  # what the control loop is doing
        self._looping = False  # execute's control loop is running
        self._last_seq: int | None = None  # the last feedback seq the control loop saw
        self._last_sent = np.zeros(self.n_joints)
        self._watchdog = Watchdog(self.clock, limits.watchdog_s, self._on_watchdog)
        self.stop_count = 0
        self.force_reads = False
        """True while a compliant or guarded move runs: a backend that reads gravity-free
        torques only on demand reads them in every cycle then."""

    # ------------------------------------------------------------------ backend primitives
    @abstractmethod
    def _connect(self) -> None:
        """Open the link and take control (``control_period_s`` is set by ``__init__``)."""

    @abstractmethod
    def _disconnect(self) -> None:
        """Release control and close the link (the arm is already stopped)."""

    @abstractmethod
    def _read_state(self) -> JointState:
        """One fresh measurement (rad, rad/s)."""

    @abstractmethod
    def _send_velocity(self, qd: np.ndarray) -> np.ndarray:
        """Send one joint velocity command (n,) [rad/s]; return what was actually sent."""

    @abstractmethod
    def _stop(self) -> None:
        """Stop now: a zero-velocity command and an emptied command queue."""

    def _send_fingers(self, closure: np.ndarray) -> None:
        """Move the fingers to ``closure`` (3,) in [0, 1] (position mode)."""
        raise FeatureUnavailable(f"the {self.backend_name} backend has no finger control")

    def _send_finger_velocity(self, rate_per_s: np.ndarray) -> None:
        """Drive the fingers at ``rate_per_s`` (3,) closure per second (force mode)."""
        raise FeatureUnavailable(f"the {self.backend_name} backend has no finger control")

    def _read_fingers(self) -> np.ndarray:
        """Finger closure (3,) in [0, 1]."""
        raise FeatureUnavailable(f"the {self.backend_name} backend has no finger control")

    def _clear_fault(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """Clear the arm's own fault flags (backends that have them)."""

    def _firmware_home(self) -> bool:
        """Start the arm's own homing move; False when the backend has none."""
        return False

    def _backend_status(self) -> dict[str, Any]:
        """Backend details for :meth:`status`."""
        return {}

    def _arm_id(self) -> str | None:
        """The identity the arm lock is taken on before ``_connect`` (``backend:serial``).

        None: nothing to lock before ``_connect``, either because the backend learns which
        arm it drives only while connecting (it then calls :meth:`_lock_arm` itself, before
        it takes control) or because no other process can reach this arm.
        """
        return None

    def _lock_arm(self, arm_id: str) -> None:
        """Take the arm's exclusive lock, held until :meth:`close` (or a failed connect).

        Raises:
            ArmBusy: (exit 4) another process drives this arm; names its PID.
        """
        if self._arm_lock is not None:
            return
        lock = ArmLock(arm_id)
        lock.acquire()
        self._arm_lock = lock

    def _release_arm(self) -> None:
        lock, self._arm_lock = self._arm_lock, None
        if lock is not None:
            lock.release()

    # ------------------------------------------------------------------ lifecycle
    def connect(self) -> None:
        """Take the arm's lock, open the link, take control and start the watchdog; from
        now until :meth:`close` SIGINT, SIGTERM and SIGHUP stop the arm alike.

        Raises:
            ArmBusy: (exit 4) another process holds this arm; names its PID.
        """
        if self._connected:
            return
        if self.limits.watchdog_s < 1.5 * self.control_period_s:
            raise ConfigError(
                f"watchdog {self.limits.watchdog_s * 1000:.0f} ms is too short for this backend's "
                f"{self.control_period_s * 1000:.0f} ms control period (needs at least "
                f"{1.5 * self.control_period_s * 1000:.0f} ms)",
                path=getattr(self.config, "source", None) or "<driver config>",
                field="safety.watchdog_ms",
            )
        if self.limits.max_torque_nm is not None and not self.reports_torque:
            raise ConfigError(
                f"the {self.backend_name} backend reports no joint torques, so the torque "
                "limit cannot be checked",
                path=getattr(self.config, "source", None) or "<driver config>",
                field="safety.max_torque_nm",
                hint="remove safety.max_torque_nm (null: off) for this backend",
            )
        self._signal = None
        self._signals_routed = signals.register(self)
        try:
            arm_id = self._arm_id()
            if arm_id is not None:
                self._lock_arm(arm_id)
            self._connect()
        except BaseException:
            self._release_arm()
            self._unroute_signals()
            raise
        self._connected = True
        self._fault = None
        self._fault_reason = None
        self._last_sent = np.zeros(self.n_joints)
        self._watchdog.start()

    def close(self) -> None:
        """Stop the arm, release control and close the link (safe to call twice).

        A stop signal during ``close`` is recorded, not raised, so it cannot cut the stop
        short. After a link fault the link is known to be gone: the release calls then fail
        too, and that is not reported again. The arm's lock is released last.
        """
        if not self._connected:
            return
        with self._deferred():
            link_lost = self._fault_reason == "link"
            try:
                try:
                    self._emergency_stop()
                finally:
                    self._watchdog.stop()
                    self._connected = False
                    try:
                        self._disconnect()
                    except DriverFault:
                        if not link_lost:
                            raise
            finally:
                self._release_arm()
                self._unroute_signals()

    def _unroute_signals(self) -> None:
        if self._signals_routed:
            self._signals_routed = False
            signals.unregister(self)

    # ------------------------------------------------------------------ stop signals
    @property
    def defers_stop_signals(self) -> bool:
        """True while moving or stopping: a stop signal is then only recorded, and the
        control loop stops the arm within one cycle."""
        return self._defer_depth > 0

    def on_stop_signal(self, signum: int, *, raised: bool) -> None:
        """Called by the signal handler (main thread) for SIGINT, SIGTERM or SIGHUP.

        The signal stays pending (the motion in progress, or else the next motion command,
        reports it as :class:`Interrupted`) unless the handler raised it as a
        ``KeyboardInterrupt`` itself (``raised``, SIGINT while idle), which nothing swallows.
        """
        if self._signal is None and not (raised and signum == signal.SIGINT):
            self._signal = signum

    @contextmanager
    def _deferred(self) -> Iterator[None]:
        """A section in which a stop signal is only recorded (motion, stop sequences);
        signal handlers run in the main thread, so only its sections count."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        self._defer_depth += 1
        try:
            yield
        finally:
            self._defer_depth -= 1

    def _take_signal(self) -> int:
        """The pending stop signal, now reported (SIGINT for a plain KeyboardInterrupt)."""
        signum, self._signal = self._signal, None
        return int(signum) if signum is not None else int(signal.SIGINT)

    @property
    def is_connected(self) -> bool:
        return self._connected

    def __enter__(self) -> ArmDriver:
        self.connect()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.close()
        except Exception as close_error:
            if exc is None:
                raise
            # the error that ended the block is the one to report
            note = getattr(exc, "add_note", None)
            if note is not None:
                note(f"while closing the driver: {type(close_error).__name__}: {close_error}")

    # ------------------------------------------------------------------ state
    def _require_connected(self) -> None:
        if not self._connected:
            raise DeviceNotConnected(
                f"the {self.backend_name} arm is not connected (call connect() or use "
                "'with open_driver(...) as arm')"
            )

    def read_state(self) -> JointState:
        """A fresh measurement of the arm (rad, rad/s)."""
        self._require_connected()
        return self._read_state()

    def joint_positions(self) -> np.ndarray:
        """Joint positions (n,) [rad] (Kinova API angles)."""
        return self.read_state().q

    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (n,) [rad/s]."""
        return self.read_state().qd

    def tool_pose(self, q: np.ndarray | None = None) -> np.ndarray:
        """``base_T_tool`` (4, 4) by forward kinematics at ``q`` (default: measured)."""
        if self.limits.fk is None:
            raise FeatureUnavailable("tool pose needs the robot model's forward kinematics")
        q = self.joint_positions() if q is None else np.asarray(q, float)
        return np.asarray(self.limits.fk(q), float)

    @property
    def fault(self) -> str | None:
        """The latched fault (watchdog, link, joint error ...), None when healthy."""
        return self._fault

    def clear_fault(self) -> None:
        """Acknowledge a latched fault (and clear the arm's own flags) after a stop."""
        self._require_connected()
        self._clear_fault()
        self._fault = None
        self._fault_reason = None

    def status(self) -> ArmStatus:
        """Joint state, tool position, fingers, fault and backend details."""
        self._require_connected()
        state = self._read_state()
        fingers = state.fingers
        if fingers is None and self.has_fingers:
            fingers = self._read_fingers()
        return ArmStatus(
            backend=self.backend_name,
            connected=True,
            q_rad=state.q,
            qd_rad_s=state.qd,
            tool_position_m=tool_position(self.limits, state.q),
            fingers=fingers,
            fault=self._fault or state.fault,
            moving=bool(np.any(np.abs(state.qd) > np.deg2rad(0.5))),
            extra=self._backend_status(),
        )

    # ------------------------------------------------------------------ commands
    def stop(self) -> None:
        """Stop at once (callable from any thread); a running ``execute`` ends ``stopped``.

        Raises:
            DriverFault: the stop sequence could not be sent (the link is down: the arm
                stops on its own when its command stream ends).
        """
        self._require_connected()
        self._stop_requested.set()
        with self._deferred():
            failure = self._emergency_stop()
        if failure is not None:
            raise DriverFault(f"stop could not be sent: {failure}", hint=CHECK_THE_ARM)

    def _emergency_stop(self) -> str | None:
        """Send the stop sequence; returns why it failed, None when it went out."""
        with self._send_lock:
            self._watchdog.disarm()
            self._last_sent = np.zeros(self.n_joints)
            self.stop_count += 1
            try:
                self._stop()
            except Exception as exc:  # the link may be what failed; report, do not mask
                return f"{type(exc).__name__}: {exc}"
        return None

    def _on_watchdog(self, gap_s: float, unchecked_s: float) -> None:
        """The watchdog fired: stop, and latch a fault that names what held the loop up."""
        failure = self._emergency_stop()
        limit_ms = self.limits.watchdog_s * 1000
        busy = self._busy_step
        if unchecked_s > self.limits.watchdog_s:
            message = (
                f"the process stalled for {unchecked_s * 1000:.0f} ms (no thread of it ran: "
                f"paused, swapped out or starved of CPU), so no command went out for "
                f"{gap_s * 1000:.0f} ms (watchdog limit {limit_ms:.0f} ms)"
            )
            reason = "process_stalled"
        elif busy is not None and busy[0] == "feedback read":
            blocked = self.clock.now() - busy[1]
            message = (
                f"late feedback read: reading the arm's state has blocked for "
                f"{blocked * 1000:.0f} ms, so no command went out for {gap_s * 1000:.0f} ms "
                f"(watchdog limit {limit_ms:.0f} ms)"
            )
            reason = "feedback_blocked"
        elif busy is not None:
            blocked = self.clock.now() - busy[1]
            message = (
                f"the {busy[0]} has blocked for {blocked * 1000:.0f} ms, so no command went out "
                f"for {gap_s * 1000:.0f} ms (watchdog limit {limit_ms:.0f} ms)"
            )
            reason = "watchdog"
        elif self._looping:
            message = (
                f"the control loop fell behind: no command for {gap_s * 1000:.0f} ms (watchdog "
                f"limit {limit_ms:.0f} ms) while no read or send blocked"
            )
            reason = "watchdog"
        else:
            message = (
                f"watchdog: no command for {gap_s * 1000:.0f} ms (limit {limit_ms:.0f} ms): "
                "the caller stopped sending"
            )
            reason = "watchdog"
        self._latch(message + (f" (stop failed: {failure})" if failure else ""), reason)

    def _latch(self, message: str, reason: str) -> None:
        if self._fault is None:
            self._fault = message
            self._fault_reason = reason

    def _require_ready(self) -> None:
        self._require_connected()
        if self._signal is not None:
            signum = self._take_signal()
            raise Interrupted(
                f"{signals.signal_name(signum)} received before this motion; nothing was sent",
                signum=signum,
            )
        if self._fault is not None:
            raise DriverFault(f"{self._fault} (call clear_fault() before moving again)")

    def _safe_send(self, qd_request: np.ndarray, state: JointState):
        """Clip, check the predicted tool position, send; returns (clip, sent)."""
        clip = clip_velocity(
            qd_request, state.q, self._last_sent, self.control_period_s, self.limits, state.qd
        )
        if self.limits.workspace_enabled:
            p_next = tool_position(self.limits, state.q + clip.qd * self.control_period_s)
            assert p_next is not None
            face = self.limits.outside_workspace(p_next)
            if face is not None:
                raise _Stop(f"tool would leave the workspace box: {face}", "workspace")
        with self._send_lock:
            if self._stop_requested.is_set() or self._fault is not None:
                return clip, np.zeros(self.n_joints)
            self._busy_step = ("command send", self.clock.now())
            try:
                sent = np.asarray(self._send_velocity(clip.qd), float)
            finally:
                self._busy_step = None
            self._last_sent = sent
            self._watchdog.kick(self.clock.now(), moving=bool(np.any(sent != 0.0)))
        return clip, sent

    def _read_in_loop(self) -> JointState:
        """``_read_state`` marked as the loop's current step (the watchdog names it)."""
        self._busy_step = ("feedback read", self.clock.now())
        try:
            state = self._read_state()
        finally:
            self._busy_step = None
        return state

    def _check_state(self, state: JointState, q_plan: np.ndarray | None, stale: int) -> None:
        if state.fault:
            raise _Stop(f"the arm reports a fault: {state.fault}", "joint_fault")
        if stale >= _STALE_CYCLES:
            raise _Stop(
                f"feedback stalled: no fresh measurement for {stale} cycles", "feedback_stalled"
            )
        lim = self.limits
        outside = (state.q < lim.lower - 1e-9) | (state.q > lim.upper + 1e-9)
        if outside.any():
            j = int(np.argmax(outside))
            raise _Stop(
                f"joint {j + 1} measured at {np.rad2deg(state.q[j]):.2f} deg, outside its "
                f"limits [{np.rad2deg(lim.lower[j]):.1f}, {np.rad2deg(lim.upper[j]):.1f}] deg",
                "limit",
            )
        if lim.max_torque_nm is not None and state.torque is not None:
            over = np.abs(state.torque) > lim.max_torque_nm
            if over.any():
                j = int(np.argmax(np.abs(state.torque) - lim.max_torque_nm))
                raise _Stop(
                    f"joint {j + 1} torque {state.torque[j]:.2f} N m over its limit "
                    f"{lim.max_torque_nm[j]:.2f} N m: blocked, or pulling something that does "
                    "not give?",
                    "torque",
                )
        if lim.workspace_enabled:
            p = tool_position(lim, state.q)
            assert p is not None
            face = lim.outside_workspace(p)
            if face is not None:
                raise _Stop(f"tool measured outside the workspace box: {face}", "workspace")
        if q_plan is not None:
            err = np.abs(q_plan - state.q)
            j = int(np.argmax(err))
            if err[j] > lim.max_tracking_error_rad:
                raise _Stop(
                    f"joint {j + 1} is {np.rad2deg(err[j]):.2f} deg from the plan (limit "
                    f"{np.rad2deg(lim.max_tracking_error_rad):.1f} deg) while the loop ran on "
                    "time: blocked or collided?",
                    "tracking",
                )

    # ------------------------------------------------------------------ after a stop
    def _await_rest(self, state: JointState) -> JointState:
        """Before a trajectory: when a joint still moves faster than
        ``limits.rest_speed_rad_s`` (the arm settling after a stop, a gripper's squeeze
        nudging it), read it until it is at rest, at most ``limits.rest_timeout_s``, and
        return the last reading. Nothing is sent: the previous motion ended with the arm
        stopped. Still moving after that, the start check refuses the trajectory (exit 4)."""
        lim = self.limits
        start = self.clock.now()
        self.last_rest_wait_s = 0.0
        while float(np.max(np.abs(np.asarray(state.qd, float)))) > lim.rest_speed_rad_s:
            elapsed = self.clock.now() - start
            if elapsed >= lim.rest_timeout_s:
                break
            self.clock.sleep(self.control_period_s)
            state = self._read_state()
            self.last_rest_wait_s = self.clock.now() - start
        return state

    def _confirm_rest(self, failure: str | None, cursor: _Cursor | None = None) -> RestCheck:
        """Read the arm after a stop until every joint is below ``limits.rest_speed_rad_s``
        or ``limits.rest_timeout_s`` has passed; each fresh reading becomes a ``stop`` row of
        ``cursor.log`` (zero velocity commanded). Only fresh readings count: feedback whose
        seq does not change (stalled) proves nothing."""
        lim = self.limits
        threshold, timeout = lim.rest_speed_rad_s, lim.rest_timeout_s
        start = self.clock.now()
        last_seq = self._last_seq
        readings, speed, joint, after = 0, float("nan"), None, 0.0
        problem: str | None = None
        zeros = np.zeros(self.n_joints)
        while True:
            try:
                state = self._read_state()
            except Exception as exc:  # the link may be gone: that is the finding
                problem = f"it cannot be read after the stop ({type(exc).__name__}: {exc})"
                break
            elapsed = self.clock.now() - start
            if state.seq != last_seq:
                last_seq = state.seq
                readings += 1
                speeds = np.abs(np.asarray(state.qd, float))
                joint = int(np.argmax(speeds))
                speed, after = float(speeds[joint]), elapsed
                if cursor is not None and cursor.log is not None:
                    self._log_row(
                        cursor.log,
                        cursor.tau + elapsed,
                        cursor.sample,
                        PHASE_STOP,
                        cursor.q_plan,
                        zeros,
                        zeros,
                        zeros,
                        state,
                        np.zeros(self.n_joints, bool),
                        0.0,
                    )
                if speed <= threshold:
                    return RestCheck(
                        True, speed, joint, after, readings, threshold, timeout, failure
                    )
            if elapsed >= timeout:
                break
            self.clock.sleep(self.control_period_s)
        if readings == 0 and problem is None:
            problem = (
                f"its feedback did not change for {timeout:.1f} s after the stop (stalled), so "
                "it is not known to be at rest"
            )
        at_rest = None if readings == 0 else False
        return RestCheck(
            at_rest, speed, joint, after, readings, threshold, timeout, failure, problem
        )

    def _interrupted(self, cursor: _Cursor | None, where: str) -> Interrupted:
        """Stop, confirm, and the :class:`Interrupted` to raise (``.log``, ``.stop_check``)."""
        failure = self._emergency_stop()
        check = self._confirm_rest(failure, cursor)
        signum = self._take_signal()
        text = f"interrupted by {signals.signal_name(signum)} {where}; {check.describe()}"
        exc = Interrupted(text, signum=signum, hint=None if check.confirmed else CHECK_THE_ARM)
        exc.stop_check = check.to_dict()  # type: ignore[attr-defined]
        exc.log = (  # type: ignore[attr-defined]
            None
            if cursor is None or cursor.log is None
            else cursor.log.build("interrupted", text, stop_check=check.to_dict())
        )
        return exc

    def _fault_stop(self, cause: str, reason: str, cursor: _Cursor | None) -> MotionFault:
        """Stop, latch, confirm, and the fault to raise: :class:`MotionFault` (exit 5) when
        the arm was measured at rest, :class:`StopNotConfirmed` (exit 6) otherwise."""
        failure = self._emergency_stop()
        self._latch(cause, reason)
        check = self._confirm_rest(failure, cursor)
        cycles = "" if cursor is None or cursor.log is None else f" after {cursor.cycles} cycles"
        if reason == "link" and check.stop_failure is not None and check.at_rest is None:
            text = (
                f"link to the arm lost during motion{cycles} ({cause}): the stop could not be "
                "sent and the arm cannot be read, so it is not known to have stopped (it "
                "should stop on its own once commands stop arriving)"
            )
        elif reason == "link" and not check.confirmed:
            text = f"link fault during motion{cycles} ({cause}); {check.describe()}"
        else:
            text = f"{cause}{cycles}; {check.describe()}"
        log = None
        if cursor is not None and cursor.log is not None:
            log = cursor.log.build("fault", text, stop_check=check.to_dict())
        kind = MotionFault if check.confirmed else StopNotConfirmed
        return kind(
            text,
            reason=reason,
            log=log,
            stop_check=check.to_dict(),
            hint=None if check.confirmed else CHECK_THE_ARM,
        )

    # ------------------------------------------------------------------ motion
    def send_velocity(self, qd: np.ndarray) -> np.ndarray:
        """One safety-checked velocity command (n,) [rad/s] for jogging; returns what was sent.

        The command is clipped like every command in :meth:`execute`; the watchdog stops the
        arm unless the next command follows within ``safety.watchdog_ms``.
        """
        self._require_ready()
        self._stop_requested.clear()
        with self._deferred():
            state = self._read_state()
            try:
                self._check_state(state, None, 0)
                _, sent = self._safe_send(np.asarray(qd, float), state)
            except _Stop as stop:
                raise self._fault_stop(str(stop), stop.reason, None) from None
        return sent

    def execute(
        self,
        trajectory: JointTrajectory,
        *,
        kp_per_s: float | None = None,
        compliance: Any = None,
        guard: Any = None,
    ) -> ExecutionLog:
        """Stream ``trajectory`` at the control rate with position-feedback correction.

        Each cycle: read the arm, command ``qd_plan + kp * (q_plan - q_measured)`` clipped by
        the safety caps, log. With ``compliance`` (a
        :class:`~yoeo_robot.drivers.config.ComplianceConfig`, for a constrained motion) the
        plan is offset each cycle by an :class:`~yoeo_robot.drivers.compliance.Admittance`
        from the measured gravity-free torques: the tool yields to the force across its path
        (bounded; the tracking, speed, joint and workspace checks apply to the offset plan).
        A backend that reports no gravity-free torque runs the motion stiff (the log's
        ``compliance`` says so). With ``guard`` (a
        :class:`~yoeo_robot.drivers.config.ContactGuardConfig`, for a reach onto a grasp) the
        move ends at contact: completed when the force on the tool grew by the guard's figure
        within its distance of the plan's end, a :class:`MotionFault` (reason ``contact``)
        further out. After the last sample the last pose is held until the error is
        under ``control.settle_tolerance_deg`` (at most ``control.settle_s``), then the arm
        is stopped (zero velocity and an emptied FIFO). A motion that ends early (a fault, a
        stop signal, :meth:`stop`) ends with the readings taken after the stop until the arm
        is at rest (``safety.rest_speed_deg_s``, at most ``safety.rest_timeout_s``).

        Raises:
            TrajectoryRefusal: (exit 4) before anything is sent.
            MotionFault: (exit 5) a fault during motion; the arm was stopped and measured at
                rest; ``.log``, ``.stop_check``.
            StopNotConfirmed: (exit 6) a fault during motion after which the arm could not be
                confirmed at rest (link lost, stop not sent, still moving); ``.log``.
            Interrupted: (exit 128 + signal: 130 SIGINT, 143 SIGTERM, 129 SIGHUP) a stop
                signal during motion; the arm was stopped; ``.log``, ``.stop_check``.
            DriverFault: a latched fault was not cleared.
        """
        self._require_ready()
        kp = self.kp_per_s if kp_per_s is None else float(kp_per_s)
        state = self._await_rest(self._read_state())
        check_trajectory(trajectory, self.limits, q_start=state.q, qd_start=state.qd)
        cursor = _Cursor(LogBuilder(self.n_joints, self.control_period_s, self.backend_name))
        cursor.q_plan = trajectory.q[0]
        self._stop_requested.clear()
        self._last_seq = state.seq
        with self._deferred():
            try:
                self._looping = True
                try:
                    status, message = self._run(trajectory, kp, cursor, compliance, guard)
                finally:
                    self._looping = False
            except (_Interrupt, KeyboardInterrupt):
                raise self._interrupted(cursor, f"after {cursor.cycles} cycles") from None
            except _Stop as stop:
                raise self._fault_stop(str(stop), stop.reason, cursor) from None
            except FifoFull as exc:
                cause = (
                    f"the arm's trajectory FIFO overflowed: it takes points slower than the "
                    f"driver sends them ({exc})"
                )
                raise self._fault_stop(cause, "fifo", cursor) from exc
            except (DriverFault, OSError) as exc:
                raise self._fault_stop(f"{type(exc).__name__}: {exc}", "link", cursor) from exc
            except BaseException as exc:
                failure = self._emergency_stop()
                check = self._confirm_rest(failure, cursor)
                exc.log = cursor.log.build(  # type: ignore[attr-defined]
                    "error", f"{type(exc).__name__}: {exc}", stop_check=check.to_dict()
                )
                raise
            stop_check = None
            if status == "stopped":  # stop() sent the sequence from another thread
                check = self._confirm_rest(None, cursor)
                stop_check = check.to_dict()
                message = f"{message}; {check.describe()}"
            if self._signal is not None:
                # a stop signal came during the final stop: the arm is stopped, report it
                raise self._interrupted(cursor, "during the final stop")
        return cursor.log.build(status, message, stop_check=stop_check)

    def _force_aware(self, kind: str, config: Any, trajectory: JointTrajectory, cursor: _Cursor):
        """The motion's admittance (``kind`` compliance) or contact guard (``guard``), or
        None (with the reason in the log) when it cannot run."""
        if config is None or not getattr(config, "enabled", False):
            return None
        assert cursor.log is not None
        why = None
        if self.limits.fk is None:
            why = "no forward kinematics"
        elif not self.reports_torque:
            why = "the backend reports no torque"
        if why is not None:
            setattr(cursor.log, kind, {"active": False, "why": why})
            return None
        from yoeo_robot.drivers.compliance import Admittance, ContactGuard

        if kind == "compliance":
            made = Admittance(config, self.limits.fk, trajectory, self.control_period_s)
        else:
            made = ContactGuard(config, self.limits.fk, trajectory)
        setattr(cursor.log, kind, made)
        return made

    def _run(
        self,
        trajectory: JointTrajectory,
        kp: float,
        cursor: _Cursor,
        compliance: Any = None,
        guard: Any = None,
    ) -> tuple[str, str]:
        admittance = self._force_aware("compliance", compliance, trajectory, cursor)
        contact = self._force_aware("guard", guard, trajectory, cursor)
        self.force_reads = admittance is not None or contact is not None
        try:
            return self._stream(trajectory, kp, cursor, admittance, contact)
        finally:
            self.force_reads = False

    def _stream(
        self, trajectory: JointTrajectory, kp: float, cursor: _Cursor, admittance, contact
    ) -> tuple[str, str]:
        clock = self.clock
        log = cursor.log
        assert log is not None
        period = self.control_period_s
        dt = trajectory.dt
        last = len(trajectory) - 1
        duration = last * dt
        settle_s = float(self.config.control.settle_s)
        settle_tol = float(np.deg2rad(self.config.control.settle_tolerance_deg))
        stall_s = self.limits.watchdog_s
        t0 = clock.now()
        k = 0
        last_seq: int | None = None
        stale = 0
        cycle_end = t0
        while True:
            deadline = t0 + k * period
            clock.sleep_until(deadline)
            now = clock.now()
            self._raise_pending()
            late = now - deadline
            if late > stall_s:
                # the watchdog's thread checks every few ms: if it did not run either, the
                # whole process stood still (even in the middle of a cycle)
                unchecked = self._watchdog.paused_s(now, within_s=late)
                if unchecked > stall_s / 2:
                    cause = (
                        f"the process stalled for {unchecked * 1000:.0f} ms (no thread of it "
                        "ran: paused, swapped out or starved of CPU)"
                    )
                elif cycle_end - deadline > stall_s / 2:
                    cause = (
                        f"the control loop fell behind: one cycle took "
                        f"{(cycle_end - cursor.cycle_start) * 1000:.0f} ms"
                    )
                else:
                    cause = (
                        f"the control loop stalled for {late * 1000:.0f} ms (it woke that late "
                        "while the rest of the process ran)"
                    )
                raise _Stop(
                    f"{cause}; no command went out meanwhile (limit {stall_s * 1000:.0f} ms)",
                    "process_stalled",
                )
            if late >= period:
                k = int((now - t0) / period)  # missed cycles: follow the clock, not the count
                deadline = t0 + k * period
            cursor.cycle_start = now
            tau = k * period
            i = min(round(tau / dt), last)
            cursor.tau, cursor.sample, cursor.q_plan = tau, i, trajectory.q[i]
            if self._stop_requested.is_set():
                self._log_stop(log, tau, trajectory, now - deadline)
                return "stopped", f"stopped on request after {len(log) - 1} cycles"
            state = self._read_in_loop()
            stale = stale + 1 if state.seq == last_seq else 0
            last_seq = state.seq
            self._last_seq = state.seq
            if tau <= duration + 1e-12:
                q_plan, qd_plan, phase = trajectory.q[i], trajectory.qd[i], PHASE_TRACK
            else:
                i = last
                q_plan, qd_plan, phase = trajectory.q[last], np.zeros(self.n_joints), PHASE_SETTLE
            if admittance is not None:
                if state.torque_gravity_free is None:
                    log.compliance = {"active": False, "why": "no gravity-free torque read"}
                    admittance = None
                else:
                    if phase == PHASE_TRACK:
                        rate = admittance.update(state.q, qd_plan, state.torque_gravity_free)
                        qd_plan = qd_plan + rate
                    q_plan = q_plan + admittance.dq
                    cursor.q_plan = q_plan
            if contact is not None and phase == PHASE_TRACK:
                if state.torque_gravity_free is None:
                    log.guard = {"active": False, "why": "no gravity-free torque read"}
                    contact = None
                elif contact.update(state.q, state.torque_gravity_free):
                    return self._contact_stop(log, contact, tau, i, q_plan, state, now - deadline)
            if phase == PHASE_SETTLE:
                err = np.abs(q_plan - state.q)
                if err.max() <= settle_tol or tau > duration + settle_s:
                    self._log_row(
                        log,
                        tau,
                        i,
                        PHASE_STOP,
                        q_plan,
                        qd_plan,
                        np.zeros_like(q_plan),
                        np.zeros_like(q_plan),
                        state,
                        np.zeros(self.n_joints, bool),
                        now - deadline,
                    )
                    failure = self._emergency_stop()
                    if failure:
                        raise DriverFault(f"final stop failed: {failure}")
                    settled = "settled" if err.max() <= settle_tol else "settle time over"
                    return "completed", (
                        f"completed, {settled}: max final error {np.rad2deg(err.max()):.3f} deg"
                    )
            self._check_state(state, q_plan, stale)
            request = qd_plan + kp * (q_plan - state.q)
            clip, sent = self._safe_send(request, state)
            self._log_row(
                log,
                tau,
                i,
                phase,
                q_plan,
                qd_plan,
                request,
                sent,
                state,
                clip.clipped,
                now - deadline,
            )
            cursor.cycles = len(log)
            cycle_end = clock.now()
            k += 1

    def _contact_stop(self, log, guard, tau, i, q_plan, state, late) -> tuple[str, str]:
        """The guard met contact: stop the arm (the normal final stop); completed at the
        grasp, a fault (reason ``contact``) short of it."""
        hit = guard.hit
        if not hit["at_grasp"]:
            raise _Stop(
                f"the tool met {hit['force_n']:.1f} N of contact {hit['short_mm']:.0f} mm before "
                f"the end of the reach (guard: within {guard.max_short * 1000:.0f} mm)",
                "contact",
            )
        zeros = np.zeros(self.n_joints)
        self._log_row(
            log,
            tau,
            i,
            PHASE_STOP,
            q_plan,
            zeros,
            zeros,
            zeros,
            state,
            np.zeros(self.n_joints, bool),
            late,
        )
        failure = self._emergency_stop()
        if failure:
            raise DriverFault(f"final stop failed: {failure}")
        return "completed", (
            f"completed at contact: {hit['force_n']:.1f} N, {hit['short_mm']:.1f} mm short of "
            "the plan's end"
        )

    def _log_row(self, log, tau, i, phase, q_plan, qd_plan, request, sent, state, clipped, late):
        log.add(
            t=tau,
            sample=i,
            phase=phase,
            q_planned=q_plan,
            qd_planned=qd_plan,
            qd_requested=request,
            qd_commanded=sent,
            q_measured=state.q,
            qd_measured=state.qd,
            clipped=clipped,
            lateness_s=late,
        )

    def _log_stop(self, log, tau, trajectory, late) -> None:
        try:
            state = self._read_state()
        except Exception:  # the stop already went out; the row is informational
            return
        self._last_seq = state.seq
        i = min(round(tau / trajectory.dt), len(trajectory) - 1)
        zeros = np.zeros(self.n_joints)
        self._log_row(
            log,
            tau,
            i,
            PHASE_STOP,
            trajectory.q[i],
            zeros,
            zeros,
            zeros,
            state,
            np.zeros(self.n_joints, bool),
            late,
        )

    def _raise_pending(self) -> None:
        if self._signal is not None:
            raise _Interrupt()
        if self._fault is not None:
            raise _Stop(self._fault, self._fault_reason or "fault")

    # ------------------------------------------------------------------ composite moves
    def move_to(self, q_goal: np.ndarray, *, scale: float = 0.5) -> ExecutionLog:
        """A checked rest-to-rest joint move to ``q_goal`` (n,) [rad] at ``scale`` of the caps.

        Continuous joints take the shortest way round.
        """
        self._require_ready()
        q_now = self._read_state().q
        goal = nearest_equivalent(q_now, np.asarray(q_goal, float), self.continuous)
        trajectory = plan_joint_move(
            q_now,
            goal,
            max_speed=self.limits.max_speed,
            max_accel=self.limits.max_accel,
            scale=scale,
        )
        return self.execute(trajectory)

    def home(self, *, scale: float = 0.5) -> ExecutionLog | None:
        """Go to the home pose: a checked joint move, or the arm's own homing if configured."""
        self._require_ready()
        if getattr(self.config, "home_mode", "trajectory") == "firmware" and self._firmware_home():
            return None
        if self.home_q is None:
            raise FeatureUnavailable("no home pose: set home_deg in the driver config")
        return self.move_to(self.home_q, scale=scale)

    # ------------------------------------------------------------------ gripper
    def gripper_state(self) -> GripperState:
        """Finger closure now."""
        self._require_connected()
        return GripperState(closure=self._read_fingers(), contact=False, mode="read")

    def open_gripper(self, *, closure: float = 0.0, timeout_s: float | None = None) -> GripperState:
        """Open all three fingers (position mode) to ``closure`` (0: fully open; a task's
        pre-shape opens them part-way) and wait until they stop."""
        if not 0.0 <= closure < 1.0:
            raise ValueError(f"an open hand's closure must be in [0, 1), got {closure}")
        return self._finger_position(np.full(N_FINGERS, float(closure)), timeout_s)

    def close_gripper(
        self,
        *,
        mode: Literal["position", "force"] = "position",
        closure: float = 1.0,
        timeout_s: float | None = None,
    ) -> GripperState:
        """Close the fingers and wait until they stop.

        Args:
            mode: ``position`` drives the fingers to ``closure``; ``force`` streams a closing
                speed until the fingers stall on the object (their current limit is the
                force) or close fully.
            closure: target closure in [0, 1] for position mode.
            timeout_s: give up after this long (default ``gripper.timeout_s``).
        """
        if mode == "position":
            if not 0.0 <= closure <= 1.0:
                raise ValueError(f"closure must be in [0, 1], got {closure}")
            return self._finger_position(np.full(N_FINGERS, closure), timeout_s)
        if mode == "force":
            return self._finger_force(timeout_s)
        raise ValueError(f"unknown gripper mode {mode!r} (valid: position, force)")

    def _finger_wait(self, timeout_s, poll, done) -> tuple[np.ndarray, bool]:
        cfg = self.config.gripper
        timeout = cfg.timeout_s if timeout_s is None else timeout_s
        start = self.clock.now()
        best = self._read_fingers()
        last_progress = start
        while True:
            if self._signal is not None:
                raise _Interrupt()
            poll()
            self.clock.sleep(BASE_CYCLE_S)
            now = self.clock.now()
            closure = self._read_fingers()
            if done(closure):
                return closure, False
            if np.max(np.abs(closure - best)) > cfg.stall_tolerance:
                best = closure
                last_progress = now
            elif now - last_progress >= cfg.stall_s:
                return closure, True
            if now - start > timeout:
                raise DriverFault(
                    f"fingers did not settle within {timeout:.1f} s "
                    f"(closure {np.round(closure, 3).tolist()})"
                )

    def _finger_position(self, target: np.ndarray, timeout_s) -> GripperState:
        self._require_ready()
        with self._deferred():
            try:
                self._send_fingers(target)
                closure, stalled = self._finger_wait(
                    timeout_s, lambda: None, lambda c: bool(np.all(np.abs(c - target) < 0.01))
                )
            except (_Interrupt, KeyboardInterrupt):
                raise self._interrupted(None, "during a gripper move") from None
        contact = stalled and bool(np.any(closure < target - 0.01))
        return GripperState(closure=closure, contact=contact, mode="position")

    def _finger_force(self, timeout_s) -> GripperState:
        self._require_ready()
        rate = np.full(N_FINGERS, float(self.config.gripper.force_close_speed_per_s))
        with self._deferred():
            try:
                closure, stalled = self._finger_wait(
                    timeout_s,
                    lambda: self._send_finger_velocity(rate),
                    lambda c: bool(np.all(c >= FULLY_CLOSED)),
                )
            except (_Interrupt, KeyboardInterrupt):
                raise self._interrupted(None, "during a gripper move") from None
            finally:
                self._send_finger_velocity(np.zeros(N_FINGERS))
        return GripperState(closure=closure, contact=stalled, mode="force")


class _Interrupt(Exception):
    """Internal: a stop signal (SIGINT, SIGTERM, SIGHUP) was received during motion."""
