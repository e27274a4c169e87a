"""Executing a checked plan on an arm, and the safety re-check before anything moves.

:func:`check_plan_safety` runs the driver layer's own trajectory checks
(:func:`yoeo_robot.drivers.safety.check_trajectory`: joint limits with margin, speed,
acceleration and step caps, the tool workspace box) on every move of the plan, each from
where the previous one ends and the first from the arm's measured state, so a refusal
comes before the first command, not halfway through the task.

:func:`execute_plan` then streams the segments in order: moves through
:meth:`ArmDriver.execute` (which checks again and stops the arm on any fault or Ctrl-C),
gripper steps through ``open_gripper`` / ``close_gripper``. What was executed is appended to
the caller's list as it happens, so a fault or an interrupt still leaves the log of every
finished segment (and the partial one, from the exception's ``log``). On an arm whose fingers
report where they stopped, :func:`grasp_verdict` judges the grasp before the held motion
(:class:`EmptyGrasp`, :class:`OffCentreGrasp`: the run lets go and tries again).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from yoeo_robot.drivers.base import FULLY_CLOSED
from yoeo_robot.drivers.errors import DriverFault
from yoeo_robot.geometry import invert, rotation_angle_rad
from yoeo_robot.planning.planner import TaskPlan
from yoeo_robot.simcheck import ExecutedSegment
from yoeo_robot.trajectory import fade_offset, shift_offset

__all__ = [
    "EmptyGrasp",
    "GraspCheck",
    "OffCentreGrasp",
    "SegmentRun",
    "check_plan_safety",
    "execute_plan",
    "grasp_verdict",
    "held_motion_frame",
    "rebase_held_motion",
    "status_of_error",
]


@dataclass
class SegmentRun:
    """One executed (or partly executed) segment.

    Attributes:
        index: the segment's place among every segment the run executed (a run that let go
            of an empty grasp goes on with the next plan's segments).
        name, kind: the plan segment's name and kind.
        log: the driver's :class:`~yoeo_robot.drivers.base.ExecutionLog` (moves).
        gripper: finger state after a gripper step (closure, contact, mode).
        wall_s: wall-clock time the segment took [s].
        status: ``completed``, or how it ended otherwise: the log's status for a move
            (``interrupted``, ``fault``, ``stopped``, ``error``), and for a segment without a
            log what its error was (:func:`status_of_error`).
    """

    index: int
    name: str
    kind: str
    log: Any = None
    gripper: dict[str, Any] | None = None
    wall_s: float = 0.0
    status: str = "completed"
    extra: dict[str, Any] = field(default_factory=dict)

    def executed(self) -> ExecutedSegment:
        """The segment as the simulated check reads it."""
        q = np.zeros((0, 6)) if self.log is None else np.asarray(self.log.q_measured, float)
        closure = None
        if self.gripper is not None:
            closure = np.asarray(self.gripper["closure"], dtype=float)
        return ExecutedSegment(self.name, self.kind, q, closure)

    def summary(self) -> dict[str, Any]:
        item: dict[str, Any] = {
            "index": self.index,
            "name": self.name,
            "kind": self.kind,
            "status": self.status,
            "wall_s": round(self.wall_s, 4),
        }
        if self.log is not None:
            item["log"] = self.log.summary()
        if self.gripper is not None:
            item["gripper"] = self.gripper
        item.update(self.extra)
        return item


SIDE_FINGERS = {1: 1.0, 2: -1.0}
"""Three-finger hand (finger 1 on the tool's +x, fingers 2 and 3 on its -x side at y = -22
and +22 mm: kinova-ros's knuckles): for the finger that closed past the part, the sign
along the tool's y of the way to the part."""


@dataclass(frozen=True)
class GraspCheck:
    """What a grasp must hold before the held motion (:func:`execute_plan`).

    Attributes:
        hold_fingers: the fingers that must stop short of fully closed.
        recentre: raise :class:`OffCentreGrasp` when the fingers on the part are two of
            three and the one past it is finger 2 or 3 (see :data:`SIDE_FINGERS`).
    """

    hold_fingers: int = 1
    recentre: bool = False


def _closure_text(gripper: dict[str, Any]) -> str:
    return ", ".join(f"{c:.2f}" for c in gripper["closure"])


class EmptyGrasp(Exception):
    """The hand closed on nothing it can hold by: fewer fingers stopped on the part than
    the task needs (:class:`GraspCheck`), on an arm whose fingers sense what they hold
    (``senses_grasp``). Raised by :func:`execute_plan` before the held motion starts; the
    arm is at rest at the grasp, the fingers closed."""

    def __init__(self, gripper: dict[str, Any], stopped: int, needed: int) -> None:
        what = "nothing" if stopped == 0 else f"{stopped} finger(s) on something, of {needed}"
        super().__init__(f"the fingers closed on {what} (closure {_closure_text(gripper)})")
        self.gripper = gripper


class OffCentreGrasp(Exception):
    """Two fingers of three stopped on the part and finger 2 or 3 closed past it: the part
    lies ``toward_y`` (a sign along the tool's y at the grasp) of where the hand took it."""

    def __init__(self, gripper: dict[str, Any], missed: int) -> None:
        super().__init__(
            f"finger {missed + 1} closed past the part (closure {_closure_text(gripper)})"
        )
        self.gripper = gripper
        self.toward_y = SIDE_FINGERS[missed]


def grasp_verdict(gripper: dict[str, Any], check: GraspCheck) -> Exception | None:
    """What the fingers after a force close say of a grasp: :class:`EmptyGrasp`,
    :class:`OffCentreGrasp` or None (it holds as the task needs)."""
    closure = [float(c) for c in gripper["closure"]]
    stopped = [c < FULLY_CLOSED for c in closure]
    needed = min(check.hold_fingers, len(closure))
    if sum(stopped) < max(needed, 1):
        return EmptyGrasp(gripper, sum(stopped), needed)
    missed = [i for i, s in enumerate(stopped) if not s]
    if check.recentre and len(closure) == 3 and len(missed) == 1 and missed[0] in SIDE_FINGERS:
        return OffCentreGrasp(gripper, missed[0])
    return None


def status_of_error(exc: BaseException) -> str:
    """A segment's status from the error that ended it: ``interrupted`` (a stop signal or
    Ctrl-C), ``refused`` (nothing sent), ``fault`` (the arm or its link) or ``error``."""
    from yoeo_robot.errors import HardwareFault, Interrupted, SafetyRefusal

    if isinstance(exc, Interrupted | KeyboardInterrupt):
        return "interrupted"
    if isinstance(exc, SafetyRefusal):
        return "refused"
    if isinstance(exc, HardwareFault):
        return "fault"
    return "error"


HELD_SHORT = 0.1
"""A finger left this much more closed than an opening asked for is held by what it let go
of (its tip wedged behind a drawer's bar, pressed there by the part's pull)."""


FREEING_TIMEOUT_S = 1.0
"""How long the freeing full opening waits for the fingers [s]."""


def _open_to(arm: Any, closure: float, run: SegmentRun, senses: bool) -> dict[str, Any]:
    """The fingers opened to ``closure``; on an arm whose fingers report where they stopped
    (``senses``), a finger held short of it (:data:`HELD_SHORT`) is freed by opening the hand
    fully, then brought back to ``closure`` before anything moves (the fingers stay inside
    the envelope the plan was checked with). On sim:9502 two fingers stayed at 0.92 of a
    0.70 opening and the back-off dragged the drawer to its end stop."""
    gripper = _gripper_dict(arm.open_gripper(closure=closure))
    held = gripper.get("closure") or []
    if senses and closure > 0.0 and held and max(held) > closure + HELD_SHORT:
        run.extra["held_short"] = [round(float(c), 4) for c in held]
        try:
            arm.open_gripper(closure=0.0, timeout_s=FREEING_TIMEOUT_S)
        except DriverFault:
            pass  # a finger still creeping free: the opening below waits for it
        gripper = _gripper_dict(arm.open_gripper(closure=closure))
    return gripper


def check_plan_safety(plan: TaskPlan, limits: Any, q_start: np.ndarray) -> dict[str, Any]:
    """Check every move of ``plan`` against the driver's safety ``limits`` (chained from
    ``q_start`` [rad]); raises the driver layer's :class:`TrajectoryRefusal` (exit 4)."""
    from yoeo_robot.drivers.safety import check_trajectory

    q = np.asarray(q_start, dtype=float)
    checked = 0
    samples = 0
    for seg in plan.segments:
        if seg.trajectory is None:
            continue
        check_trajectory(seg.trajectory, limits, q_start=q)
        q = seg.trajectory.q[-1]
        checked += 1
        samples += len(seg.trajectory)
    return {"moves_checked": checked, "samples": samples}


def _gripper_dict(state: Any) -> dict[str, Any]:
    return {
        "closure": np.round(np.asarray(state.closure, dtype=float), 4).tolist(),
        "contact": bool(state.contact),
        "mode": state.mode,
    }


OFFSET_CARRIED_RAD = float(np.deg2rad(0.05))
"""A force-aware move that ended further than this off its plan's end shifts the next
move's start (the settle tolerance: closer is on the plan)."""


def _force_setting(arm: Any, name: str) -> Any:
    """The arm's ``control.compliance`` or ``control.guard`` settings (None: off)."""
    control = getattr(getattr(arm, "config", None), "control", None)
    setting = getattr(control, name, None)
    return setting if setting is not None and setting.enabled else None


def _force_aware(log: Any) -> bool:
    """Whether the move ran with compliance or a contact guard (it may end off its plan)."""
    return any(
        info and info.get("active")
        for info in (getattr(log, "compliance", None), getattr(log, "guard", None))
    )


def _offset_from(q_measured: np.ndarray, planned_end: np.ndarray) -> np.ndarray | None:
    """How far the arm stands from where a force-aware move was planned to end [rad]: a
    compliant motion's yield, a reach stopped at contact; None within the settle tolerance."""
    offset = np.asarray(q_measured, float) - np.asarray(planned_end, float)
    return offset if np.abs(offset).max() > OFFSET_CARRIED_RAD else None


REBASE_STRIDE = 10
"""Samples between the held motion's re-based knots (0.1 s at 100 Hz); the correction is a
cubic spline through them."""


def _pose_error(target: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(position, rotation vector) from ``pose`` to ``target`` (6,), base axes."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_matrix(target[:3, :3] @ pose[:3, :3].T).as_rotvec()
    return np.concatenate([target[:3, 3] - pose[:3, 3], rot])


TWIST_RADIUS_M = 0.03
"""A turn whose axis passes this close to the grasp is a twist of a part in the hand (a
knob): the closing fingers centre the part on the hand, so the turn goes about the hand's
own axis where it stands, not about the estimated axis."""


def held_motion_frame(plan: Any) -> str:
    """``part`` when the held motion turns about an axis away from the hand (a lid's hinge)
    or moves along a line, ``hand`` for a twist (:data:`TWIST_RADIUS_M`)."""
    axis = getattr(plan, "joint_axis", None)
    origin = getattr(plan, "joint_origin", None)
    grasp = getattr(plan, "grasp_pose", None)
    poses = getattr(plan, "motion_poses", None)
    if axis is None or origin is None or grasp is None or poses is None or len(poses) < 2:
        return "part"
    turn = np.asarray(poses[0], float)[:3, :3].T @ np.asarray(poses[-1], float)[:3, :3]
    if rotation_angle_rad(turn) < np.radians(5.0):
        return "part"  # a pull or a push along a line
    a = np.asarray(axis, float) / max(np.linalg.norm(axis), 1e-12)
    d = np.asarray(grasp, float)[:3, 3] - np.asarray(origin, float)
    radius = float(np.linalg.norm(d - a * (a @ d)))
    return "hand" if radius < TWIST_RADIUS_M else "part"


def rebase_held_motion(
    trajectory: Any,
    q_now: np.ndarray,
    fk: Callable[[np.ndarray], np.ndarray],
    *,
    frame: str = "part",
) -> Any:
    """The held part's motion from where the hand actually grasped it.

    The plan moves the tool by the part's motion (a turn about the hinge, a pull along the
    rail) from the planned grasp. When the reach ended elsewhere (stopped at contact short of
    the plan), the hand holds the part there. ``frame="part"``: the part's joint stays where
    it is in the world and moves the same way, so each tool pose becomes
    ``T_k inv(T_grasp) T_actual``; a constant joint offset (:func:`shift_offset`) turns an arc
    about an axis displaced with the hand instead (a 28 mm short reach on a lid: the lid rose
    37 of 50 deg). ``frame="hand"``: the tool's own motion from where it stands,
    ``T_actual inv(T_grasp) T_k`` (a twist about the hand's axis). Joint targets by damped
    Gauss-Newton steps of ``fk`` from the shifted plan every :data:`REBASE_STRIDE` samples,
    the correction splined between them (velocities and accelerations follow)."""
    from scipy.interpolate import CubicSpline

    from yoeo_robot.drivers.compliance import numeric_tool_jacobian

    q_plan = np.asarray(trajectory.q, float)
    q_now = np.asarray(q_now, float)
    n_samples = len(q_plan)
    T_grasp = np.asarray(fk(q_plan[0]), float)
    T_now = np.asarray(fk(q_now), float)
    if frame == "part":
        rel = invert(T_grasp) @ T_now

        def moved(T: np.ndarray) -> np.ndarray:
            return T @ rel

    elif frame == "hand":
        rel = T_now @ invert(T_grasp)

        def moved(T: np.ndarray) -> np.ndarray:
            return rel @ T

    else:
        raise ValueError(f"frame must be 'part' or 'hand', got {frame!r}")
    knots = list(range(0, n_samples, REBASE_STRIDE))
    if knots[-1] != n_samples - 1:
        knots.append(n_samples - 1)
    correction = q_now - q_plan[0]
    corrections = []
    for i in knots:
        target = moved(np.asarray(fk(q_plan[i]), float))
        q = q_plan[i] + correction
        for _ in range(4):
            err = _pose_error(target, np.asarray(fk(q), float))
            if np.linalg.norm(err[:3]) < 1e-5 and np.linalg.norm(err[3:]) < 1e-4:
                break
            J = numeric_tool_jacobian(fk, q)
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
        correction = q - q_plan[i]
        corrections.append(correction)
    if len(knots) < 2:
        return shift_offset(trajectory, corrections[0])
    spline = CubicSpline(trajectory.t[knots], np.array(corrections), axis=0, bc_type="natural")
    t = trajectory.t
    return replace(
        trajectory,
        q=q_plan + spline(t),
        qd=trajectory.qd + spline(t, 1),
        qdd=trajectory.qdd + spline(t, 2),
    )


def execute_plan(
    arm: Any,
    plan: TaskPlan,
    runs: list[SegmentRun],
    *,
    close_mode: str = "force",
    on_first_command: Callable[[], None] | None = None,
    on_segment: Callable[[str, str], None] | None = None,
    grasp_check: GraspCheck | None = None,
    segments: tuple[Any, ...] | None = None,
) -> list[SegmentRun]:
    """Execute every segment of ``plan`` (or ``segments``, moves that follow on from where
    the arm stands: a :func:`~yoeo_robot.planning.planner.withdrawal`) on a connected
    ``arm``, appending to ``runs``.

    ``on_segment(name, event)`` is called with ``start`` before each segment and ``end``
    after it (also when it fails). With ``grasp_check`` (on an arm that ``senses_grasp``), the
    force close before a held motion is judged by :func:`grasp_verdict`, and an
    :class:`EmptyGrasp` or :class:`OffCentreGrasp` is raised after its segment is appended
    (status ``empty`` or ``off_centre``): the motion would move an empty hand, or one that
    holds the part by two fingers.

    Raises what the driver raises (:class:`MotionFault` exit 5, ``Interrupted`` exit 130,
    refusals exit 4) after appending the partial segment, with its log when there is one.
    """
    first = True
    left: np.ndarray | None = None  # the planned end of a force-aware move, which may differ
    steps = plan.segments if segments is None else segments
    if segments is not None:
        # a follow-on move fades from where the arm stands onto its path
        left = next((s.trajectory.q[0] for s in steps if s.kind == "move"), None)
    senses = bool(getattr(arm, "senses_grasp", False))
    if not senses:
        grasp_check = None
    for number, seg in enumerate(steps):
        if first and on_first_command is not None:
            on_first_command()
        first = False
        start = time.perf_counter()
        run = SegmentRun(index=len(runs), name=seg.name, kind=seg.kind)
        if on_segment is not None:
            on_segment(seg.name, "start")
        try:
            if seg.kind == "move":
                assert seg.trajectory is not None
                trajectory = seg.trajectory
                offset = None if left is None else _offset_from(arm.joint_positions(), left)
                if offset is not None:
                    # the held part's motion keeps the whole offset (the hand holds the part
                    # where it is); any other move fades back onto its plan
                    fk = getattr(getattr(arm, "limits", None), "fk", None)
                    if seg.compliant and fk is not None:
                        frame = held_motion_frame(plan)
                        trajectory = rebase_held_motion(trajectory, left + offset, fk, frame=frame)
                        run.extra["held_motion_frame"] = frame
                    elif seg.compliant:
                        trajectory = shift_offset(trajectory, offset)
                    else:
                        trajectory = fade_offset(trajectory, offset)
                    run.extra["start_offset_deg"] = np.round(np.rad2deg(offset), 3).tolist()
                run.log = arm.execute(
                    trajectory,
                    compliance=_force_setting(arm, "compliance") if seg.compliant else None,
                    guard=_force_setting(arm, "guard") if seg.guarded else None,
                )
                run.status = run.log.status
                left = seg.trajectory.q[-1] if _force_aware(run.log) else None
            elif seg.command == "open":
                closure = 0.0 if seg.closure is None else float(seg.closure)
                run.gripper = _open_to(arm, closure, run, senses)
            elif seg.command == "close":
                run.gripper = _gripper_dict(arm.close_gripper(mode=close_mode))
                held = number + 1 < len(steps) and steps[number + 1].compliant
                if grasp_check is not None and held and close_mode == "force":
                    verdict = grasp_verdict(run.gripper, grasp_check)
                    if verdict is not None:
                        run.status = "empty" if isinstance(verdict, EmptyGrasp) else "off_centre"
                        raise verdict
            else:
                raise ValueError(f"segment {seg.name!r}: unknown gripper command {seg.command!r}")
        except BaseException as exc:
            run.log = getattr(exc, "log", None)
            if not isinstance(exc, EmptyGrasp | OffCentreGrasp):
                run.status = run.log.status if run.log is not None else status_of_error(exc)
            stop_check = getattr(exc, "stop_check", None)
            if stop_check is not None:
                run.extra["stop_check"] = stop_check
            run.wall_s = time.perf_counter() - start
            runs.append(run)
            if on_segment is not None:
                on_segment(seg.name, "end")
            raise
        run.wall_s = time.perf_counter() - start
        runs.append(run)
        if on_segment is not None:
            on_segment(seg.name, "end")
    return runs
