"""Task success judged by physics: where the part's true joint ended, and how it got there.

After a run on the physics arm (``run --mock-arm --world physics``), the MuJoCo world knows
what happened: every part's joint coordinate, what touched what and how hard, and the arm's
torques, tick by tick (:class:`~yoeo_robot.sim.physics.timeline.PhysicsTimeline`). The check:

1. the part acted on is the true part of the task's class whose joint moved furthest
   (relative to the class's threshold); when none moved, the one the plan aimed at;
2. success: its joint travelled at least the class's threshold by the end of the task's
   motion, while the hand still holds it (the same ``min_motion`` as the kinematic check:
   drawer 0.18 m, lid 45 deg, handle 27 deg, ...); what gravity does once the hand lets
   go (a lid at 50 deg falls shut) is recorded (``joint_end``), not judged, but the arm
   must not undo the work on its way out,
   the hand held it through the motion (a finger on it or on a fixture it carries, for at
   least :attr:`PhysicsCriteria.min_hold_share` of the motion's ticks; not for a press, which
   pushes with a closed fist), and no contact between the arm and the object or the table
   exceeded :attr:`PhysicsCriteria.max_contact_force_n`.

A failure gets one category (:data:`FAILURE_KINDS`), the first that applies:

============  ======================================================================
over_torque   the driver stopped the arm at its joint-torque limit during the motion
collided      the arm was blocked before the motion (stopped at its torque limit on the
              way to the grasp), or a contact force above the bound (a strike)
missed_grasp  when the gripper had closed, no finger touched the part, and no finger held
              it through the motion either (a cage round a bar that the motion pulls onto
              the fingers is a grasp)
slipped       held at the grasp, but the hand lost the part during the motion
stalled       held, yet the part did not travel far enough (blocked, stuck, too far)
pushed_back   travelled far enough, then the arm or the fingers pushed it back below the
              threshold after the release (a retreat into an opened drawer)
not_executed  the motion was not executed to its end (another fault, an interrupt)
============  ======================================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = ["FAILURE_KINDS", "PhysicsCheck", "PhysicsCriteria", "judge_physical"]

FAILURE_KINDS = (
    "over_torque",
    "collided",
    "missed_grasp",
    "slipped",
    "stalled",
    "pushed_back",
    "not_executed",
)

PRESS_CLASSES = ("slider_button",)
"""Classes pressed with a closed fist: nothing is held."""


@dataclass(frozen=True)
class PhysicsCriteria:
    """The physical check's bounds (besides each class's ``min_motion``).

    Attributes:
        max_contact_force_n: largest normal force of any arm or finger contact with the
            object [N]. The arm pushing at its torque limits reaches about 50 N at the tool
            (30.5 N m over the 0.6 m of the shoulder-to-tool lever; 6.8 N m over the 0.16 m
            hand); the hand squeezes with 40 N, and in this model a squeezing finger's
            contact peaks near 100 N for a moment (a scripted knob pull: 104 N). Above 250 N
            is a strike, not a push or a grip.
        min_hold_share: least share of the motion's ticks with a finger on the part: the part
            moved because the hand moved it, not because it was knocked (0.8: a finger may roll
            off and back on a round handle for a moment).
        max_lost_contact_s: a part short of its travel counts as slipped (not stalled)
            when no finger touched it for this long during the motion [s] (20 control
            ticks: longer than a finger rolling over an edge).
        touch_force_n: after the release, a tick counts as the hand touching the object when
            a finger is on the part or any arm or finger contact with the object exceeds
            this force [N]; the part's travel lost during such ticks is the arm's doing.
    """

    max_contact_force_n: float = 250.0
    min_hold_share: float = 0.8
    max_lost_contact_s: float = 0.2
    touch_force_n: float = 1.0


@dataclass(frozen=True)
class PhysicsCheck:
    """The outcome of :func:`judge_physical` (m or rad for joints, N, shares in [0, 1]).

    Attributes:
        success: every criterion met (None when the class has no threshold).
        category: the failure's category (:data:`FAILURE_KINDS`), None on success.
        message: one line: what was achieved, or what failed.
        target_class: the task's class.
        part_index: the true part acted on.
        joint_type: ``prismatic`` or ``revolute``.
        joint_start, joint_end: its joint coordinate before and after the run.
        joint_at_motion_end: its joint coordinate when the task's motion ended, the hand
            still holding it (None: not timed).
        motion: the travel judged: ``|joint_at_motion_end - joint_start|`` when timed, else
            ``|joint_end - joint_start|``; ``motion_deg`` too for revolute parts.
        pushed_back: travel the part lost after the release while the hand touched the
            object [m or rad] (None: not timed).
        threshold: the class's ``min_motion``.
        held_share: share of the motion's ticks with a finger on the part (None: not timed).
        grasped: a finger touched the part once the gripper had closed (None: not timed).
        peak_contact_force_n: the largest arm/finger contact force on the object [N].
        peak_torque_ratio: the largest joint torque over its limit.
        criteria: the bounds applied.
    """

    success: bool | None
    category: str | None
    message: str
    target_class: str
    part_index: int | None = None
    joint_type: str | None = None
    joint_start: float | None = None
    joint_end: float | None = None
    joint_at_motion_end: float | None = None
    motion: float | None = None
    motion_deg: float | None = None
    threshold: float | None = None
    pushed_back: float | None = None
    held_share: float | None = None
    grasped: bool | None = None
    peak_contact_force_n: float | None = None
    peak_torque_ratio: float | None = None
    criteria: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float):
                out[key] = round(value, 6)
        return out


def _longest_false(flags: np.ndarray) -> int:
    """The longest run of False in ``flags`` (ticks)."""
    best = run = 0
    for flag in flags:
        run = 0 if flag else run + 1
        best = max(best, run)
    return best


def _tick(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _window(t: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    lo = -math.inf if start is None else start
    hi = math.inf if end is None else end
    return (t >= lo - 1e-9) & (t <= hi + 1e-9)


def _after_motion(
    timeline: Any,
    start: float,
    motion_window_s: tuple[float | None, float | None] | None,
    released_s: float | None,
    criteria: PhysicsCriteria,
) -> tuple[float | None, float | None]:
    """The part's joint when the motion ended, and the travel it lost after the release
    while the hand touched the object (None, None when the timeline does not say)."""
    joint = getattr(timeline, "part_joint", None)
    if joint is None or motion_window_s is None or motion_window_s[1] is None:
        return None, None
    t = np.asarray(timeline.t_s, dtype=float)
    joint = np.asarray(joint, dtype=float)
    ended = np.flatnonzero(t <= motion_window_s[1] + 1e-9)
    if not len(ended) or len(joint) != len(t):
        return None, None
    at_end = float(joint[ended[-1]])
    gone = motion_window_s[1] if released_s is None else max(released_s, motion_window_s[1])
    after = np.flatnonzero(t > gone + 1e-9)
    if not len(after):
        return at_end, 0.0
    on = np.asarray(timeline.finger_on_part, dtype=bool)
    force = np.asarray(timeline.hand_on_object_n, dtype=float)
    travel = np.abs(joint - start)
    lost = np.clip(travel[after - 1] - travel[after], 0.0, None)
    touched = on[after] | (force[after] > criteria.touch_force_n)
    return at_end, float(lost[touched].sum())


def judge_physical(
    target_class: str,
    placed: Any,
    joints_start: Sequence[float],
    joints_end: Sequence[float],
    *,
    aimed_part: int | None,
    timeline: Any = None,
    grasp_closed_s: float | None = None,
    motion_window_s: tuple[float | None, float | None] | None = None,
    released_s: float | None = None,
    stop_reason: str | None = None,
    motion_completed: bool = True,
    criteria: PhysicsCriteria | None = None,
    min_motion: float | None = None,
) -> PhysicsCheck:
    """Judge a physics run (see the module docstring).

    Args:
        target_class: the task's class name.
        placed: the :class:`~yoeo_robot.sim.world.PlacedObject` (its parts' classes and joints).
        joints_start, joints_end: every part's joint coordinate before and after the run.
        aimed_part: the true part the plan aimed at (the one the timeline followed).
        timeline: the run's :class:`~yoeo_robot.sim.physics.timeline.PhysicsTimeline` of
            ``aimed_part`` (None: judged on the joints alone).
        grasp_closed_s: simulated time when the gripper had closed on the part (None: the
            task does not close it there).
        motion_window_s: simulated start and end of the motion segment.
        released_s: simulated time when the hand had let go of the part (the release's
            end; None: the motion's end).
        stop_reason: the driver's stop reason when it stopped the arm (``torque`` ...).
        motion_completed: the motion segment ran to its end.
        criteria: the bounds (default :class:`PhysicsCriteria`).
        min_motion: the class's threshold (default: the kinematic check's ``CRITERIA``).
    """
    from yoeo_robot.parts import CLASS_IDS, JointType
    from yoeo_robot.simcheck import CRITERIA

    criteria = criteria or PhysicsCriteria()
    bounds = asdict(criteria)
    if min_motion is None:
        if target_class not in CRITERIA:
            return PhysicsCheck(
                None, None, f"no physical check for {target_class}", target_class, criteria=bounds
            )
        min_motion = float(CRITERIA[target_class].min_motion)
    bounds["min_motion"] = min_motion
    start = np.asarray(joints_start, dtype=float)
    end = np.asarray(joints_end, dtype=float)
    cid = CLASS_IDS[target_class]
    candidates = [k for k, p in enumerate(placed.obj.parts) if p.class_id == cid]
    if not candidates:
        return PhysicsCheck(
            False, "missed_grasp", f"no {target_class} on the object", target_class, criteria=bounds
        )
    travel = {k: abs(float(end[k] - start[k])) for k in candidates}
    k = max(candidates, key=lambda j: travel[j])
    if travel[k] < 0.05 * min_motion and aimed_part in candidates:
        k = aimed_part
    part = placed.obj.parts[k]
    revolute = part.joint.joint_type == JointType.revolute
    joint_type = "revolute" if revolute else "prismatic"
    at_motion_end, pushed = _after_motion(
        timeline if k == aimed_part else None,
        float(start[k]),
        motion_window_s,
        released_s,
        criteria,
    )
    final = travel[k]
    motion = final if at_motion_end is None else abs(at_motion_end - float(start[k]))
    common: dict[str, Any] = dict(
        target_class=target_class,
        part_index=k,
        joint_type=joint_type,
        joint_start=float(start[k]),
        joint_end=float(end[k]),
        joint_at_motion_end=at_motion_end,
        motion=motion,
        motion_deg=math.degrees(motion) if revolute else None,
        threshold=min_motion,
        pushed_back=pushed,
        criteria=bounds,
    )

    def amount(value: float) -> str:
        return f"{math.degrees(value):.1f} deg" if revolute else f"{value * 100:.1f} cm"

    held_share = grasped = peak_force = peak_torque = None
    let_go = False
    if timeline is not None:
        t = np.asarray(timeline.t_s, dtype=float)
        on = np.asarray(timeline.finger_on_part, dtype=bool)
        force = np.asarray(timeline.hand_on_object_n, dtype=float)
        peak_force = float(force.max()) if len(force) else 0.0
        ratio = np.asarray(timeline.arm_torque_ratio, dtype=float)
        peak_torque = float(ratio.max()) if len(ratio) else 0.0
        if k == aimed_part and len(t):
            if grasp_closed_s is not None:
                near = np.abs(t - grasp_closed_s) <= 0.05 + 1e-9
                grasped = bool(on[near].any()) if near.any() else None
            if motion_window_s is not None:
                inside = _window(t, *motion_window_s)
                if inside.any():
                    held_share = float(on[inside].mean())
                    lost = _longest_false(on[inside]) * _tick(t)
                    let_go = lost >= criteria.max_lost_contact_s
    common.update(
        held_share=held_share,
        grasped=grasped,
        peak_contact_force_n=peak_force,
        peak_torque_ratio=peak_torque,
    )
    press = target_class in PRESS_CLASSES
    if stop_reason in ("torque", "contact") and motion_window_s is None:
        why = "at its torque limit" if stop_reason == "torque" else "at contact short of the grasp"
        return PhysicsCheck(
            False,
            "collided",
            f"the arm was blocked before the motion (stopped {why}); the "
            f"{target_class} moved {amount(motion)}",
            **common,
        )
    if stop_reason == "torque":
        return PhysicsCheck(
            False,
            "over_torque",
            f"the arm stopped at its torque limit; the {target_class} moved {amount(motion)}",
            **common,
        )
    if peak_force is not None and peak_force > criteria.max_contact_force_n:
        return PhysicsCheck(
            False,
            "collided",
            f"a contact of {peak_force:.0f} N (bound {criteria.max_contact_force_n:.0f} N); "
            f"the {target_class} moved {amount(motion)}",
            **common,
        )
    caged = held_share is not None and held_share >= criteria.min_hold_share
    if not press and grasped is False and not caged:
        # no finger on the part once closed, and none held it through the motion either (a
        # hand closed round a bar without touching it, a cage, is held once the motion
        # pulls the bar onto the fingers)
        return PhysicsCheck(
            False,
            "missed_grasp",
            f"no finger on the {target_class} when the gripper closed; it moved {amount(motion)}",
            **common,
        )
    held = press or held_share is None or held_share >= criteria.min_hold_share
    if motion >= min_motion and held:
        if final < min_motion and pushed is not None and pushed >= 0.5 * (motion - final):
            return PhysicsCheck(
                False,
                "pushed_back",
                f"the {target_class} moved {amount(motion)}, then the arm pushed it back to "
                f"{amount(final)} after the release",
                **common,
            )
        how = "" if held_share is None or press else f", held {held_share:.0%} of the motion"
        after = "" if final >= min_motion else f"; {amount(final)} once let go"
        return PhysicsCheck(
            True, None, f"the {target_class} moved {amount(motion)}{how}{after}", **common
        )
    if not motion_completed:
        return PhysicsCheck(
            False,
            "not_executed",
            f"the motion did not run to its end; the {target_class} moved {amount(motion)}",
            **common,
        )
    if not held or let_go:
        return PhysicsCheck(
            False,
            "slipped",
            f"the hand lost the {target_class} (held {held_share or 0:.0%} of the motion); it "
            f"moved {amount(motion)} of {amount(min_motion)}",
            **common,
        )
    return PhysicsCheck(
        False,
        "stalled",
        f"the {target_class} moved {amount(motion)}, short of {amount(min_motion)}",
        **common,
    )
