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
finished segment (and the partial one, from the exception's ``log``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from yoeo_robot.planning.planner import TaskPlan
from yoeo_robot.simcheck import ExecutedSegment
from yoeo_robot.trajectory import fade_offset, shift_offset

__all__ = ["SegmentRun", "check_plan_safety", "execute_plan", "status_of_error"]


@dataclass
class SegmentRun:
    """One executed (or partly executed) segment.

    Attributes:
        index: segment index in the plan.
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


def execute_plan(
    arm: Any,
    plan: TaskPlan,
    runs: list[SegmentRun],
    *,
    close_mode: str = "force",
    on_first_command: Callable[[], None] | None = None,
    on_segment: Callable[[str, str], None] | None = None,
) -> list[SegmentRun]:
    """Execute every segment of ``plan`` on a connected ``arm``, appending to ``runs``.

    ``on_segment(name, event)`` is called with ``start`` before each segment and ``end``
    after it (also when it fails).

    Raises what the driver raises (:class:`MotionFault` exit 5, ``Interrupted`` exit 130,
    refusals exit 4) after appending the partial segment, with its log when there is one.
    """
    first = True
    left: np.ndarray | None = None  # the planned end of a force-aware move, which may differ
    for index, seg in enumerate(plan.segments):
        if first and on_first_command is not None:
            on_first_command()
        first = False
        start = time.perf_counter()
        run = SegmentRun(index=index, name=seg.name, kind=seg.kind)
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
                    trajectory = (
                        shift_offset(trajectory, offset)
                        if seg.compliant
                        else fade_offset(trajectory, offset)
                    )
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
                run.gripper = _gripper_dict(arm.open_gripper(closure=closure))
            elif seg.command == "close":
                run.gripper = _gripper_dict(arm.close_gripper(mode=close_mode))
            else:
                raise ValueError(f"segment {seg.name!r}: unknown gripper command {seg.command!r}")
        except BaseException as exc:
            run.log = getattr(exc, "log", None)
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
