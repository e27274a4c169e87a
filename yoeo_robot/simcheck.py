"""The task check in simulation: did the executed motion do the task on the TRUE object?

After a run on the mock arm, the arm's measured joint log gives the tool's path (forward
kinematics of the measured joint angles, base frame). The check then

1. takes the tool pose at the end of the reach onto the grasp (the gripper closes there)
   and measures its distance to the true grasp feature of every true part of the task's
   class (for a feature the hand closes round, from the closed hand's axis: the tool point
   to where the closed fingertips meet, :data:`HAND_GRASP_DEPTH_M` ahead); the nearest
   part is the one grasped;
2. drives that part's true joint with the tool (kinematically, clipped to the joint's
   limits) in one of three ways (:attr:`CheckCriteria.drive`), and measures how far the
   part moved and how far the tool strayed from the part's motion:

   - ``follow``: the part follows the closed hand: the tool's displacement during the
     motion projected onto the true joint, a distance along a prismatic axis or an angle
     about a revolute axis;
   - ``press``: a button pushed by the closed fist (the fingers closed before the
     approach): the deepest the tool went beyond the button's true face along its press
     axis, during the reach and the motion (a tool that stops short presses nothing);
   - ``twist``: a knob turned in the closed hand about its own axis: the tool's rotation
     about the true axis (its position stays on the axis, so the angle comes from the
     tool's orientation).

Criteria (:data:`CRITERIA`, by the task's target class; each ``min_motion`` is 90 % of the
task's commanded motion):

============== ================================ =========== ================= ======
class          grasp feature (tolerance)        motion      deviation         drive
============== ================================ =========== ================= ======
slider_drawer  handle or front top edge (2 cm)  >= 0.18 m   lateral <= 2 cm   follow
hinge_lid      handle or free edge (3 cm)       >= 45 deg   radial <= 2 cm    follow
hinge_handle   apex (2 cm)                      >= 27 deg   radial <= 2 cm    follow
hinge_door     handle or free edge (3 cm)       >= 40.5 deg radial <= 2 cm    follow
slider_button  face centre, across (1 cm)       >= 2.7 mm   lateral <= 5 mm   press
hinge_knob     axis (1 cm)                      >= 81 deg   off-axis <= 1 cm  twist
============== ================================ =========== ================= ======

hinge_door and slider_button are not shipped tasks (``unshipped_tasks/``); their criteria
follow those files (a 45 deg opening, a 3 mm press).

Lateral deviation: the tool's displacement perpendicular to the prismatic axis. Radial
deviation: change of the tool's distance from the revolute axis. Off-axis deviation: the
tool's displacement across the knob's axis. Frames: base frame, m, rad.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from yoeo_robot.parts import CLASS_IDS, JointType

__all__ = [
    "CRITERIA",
    "CheckCriteria",
    "ExecutedSegment",
    "SimCheck",
    "check_in_sim",
    "grasp_feature_distance",
    "grasp_points",
    "nearest_part",
]

FIXED_HANDLE_CLASSES = (CLASS_IDS["line_fixed_handle"], CLASS_IDS["round_fixed_handle"])


@dataclass(frozen=True)
class CheckCriteria:
    """What success means for one target class (metres, radians).

    Attributes:
        feature: ``handle_or_front_edge``, ``free_edge``, ``apex``, ``handle_or_free_edge``,
            ``face_centre`` or ``axis`` (:func:`grasp_feature_distance`).
        grasp_tolerance_m: largest tool distance from the feature at the grasp.
        min_motion: least joint travel (m for prismatic, rad for revolute).
        max_deviation_m: largest lateral (prismatic), radial (revolute, ``follow``) or
            off-axis (``twist``) deviation.
        drive: how the tool drives the joint: ``follow``, ``press`` or ``twist`` (see the
            module docstring).
    """

    feature: str
    grasp_tolerance_m: float
    min_motion: float
    max_deviation_m: float
    drive: str = "follow"


BUTTON_PRESS_M = 0.003
"""How far ``unshipped_tasks/slider_button.yaml`` presses [m] (its ``motion.distance_m``)."""

CRITERIA: dict[str, CheckCriteria] = {
    "slider_drawer": CheckCriteria("handle_or_front_edge", 0.02, 0.18, 0.02),
    "hinge_lid": CheckCriteria("handle_or_free_edge", 0.03, float(np.radians(45.0)), 0.02),
    "hinge_handle": CheckCriteria("apex", 0.02, float(np.radians(27.0)), 0.02),
    # 3 cm as the lid's free edge: the fingers pinch a 1.5-7 cm thick door's edge or close
    # round a handle's bar; 2 cm radial as the lid: more and the hand leaves the door's arc
    "hinge_door": CheckCriteria("handle_or_free_edge", 0.03, float(np.radians(40.5)), 0.02),
    # 1 cm across: the closed fingertips (about 3 cm across) still cover a 1-2.5 cm
    # button cap whose centre is 1 cm off; 5 mm sideways and the fist rubs off the cap
    "slider_button": CheckCriteria("face_centre", 0.01, 0.9 * BUTTON_PRESS_M, 0.005, drive="press"),
    # 1 cm: the fingers close round a dial of 1.2-2.8 cm radius; a hand whose centre
    # wanders 1 cm across the axis while turning drags the dial off its spindle
    "hinge_knob": CheckCriteria("axis", 0.01, float(np.radians(81.0)), 0.01, drive="twist"),
}


@dataclass(frozen=True)
class ExecutedSegment:
    """One executed plan segment.

    Attributes:
        name: the plan segment's name (``approach``, ``reach``, ``grasp``, ``motion`` ...).
        kind: ``move`` or ``gripper``.
        q_measured: (K,6) measured joint angles of a move [rad] (empty for gripper steps).
        closure: finger closure after a gripper step (3,), else None.
    """

    name: str
    kind: str
    q_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    closure: np.ndarray | None = None


@dataclass(frozen=True)
class SimCheck:
    """The outcome of :func:`check_in_sim` (base frame, metres, radians).

    Attributes:
        success: every criterion met (None when the class has no criteria).
        message: one line: the first failed criterion, or what was achieved.
        target_class: the task's class.
        part_index: the true part grasped (None when nothing of the class was near).
        grasp_error_m: tool distance from that part's grasp feature at the grasp.
        motion: joint travel achieved (m or rad) and ``motion_deg`` for revolute parts.
        deviation_m: lateral (prismatic) or radial (revolute) deviation, the maximum.
        axial_drift_m: revolute only: the tool's largest drift along the hinge axis.
        joint_type: ``prismatic`` or ``revolute``.
        joint_start, joint_end: the part's joint value before and after.
        criteria: the thresholds applied.
    """

    success: bool | None
    message: str
    target_class: str
    part_index: int | None = None
    grasp_error_m: float | None = None
    motion: float | None = None
    deviation_m: float | None = None
    axial_drift_m: float | None = None
    joint_type: str | None = None
    joint_start: float | None = None
    joint_end: float | None = None
    criteria: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        data = {k: getattr(self, k) for k in self.__dataclass_fields__}
        if self.joint_type == "revolute" and self.motion is not None:
            data["motion_deg"] = float(np.degrees(self.motion))
        return data


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    s = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def _box_distance(p_local: np.ndarray, extents: np.ndarray) -> float:
    half = np.asarray(extents, dtype=float) / 2.0
    return float(np.linalg.norm(p_local - np.clip(p_local, -half, half)))


def _handle_distance(placed: Any, k: int, tool_position: np.ndarray) -> float:
    """Distance [m] of a base-frame tool position from the nearest fixed handle that part
    ``k`` carries (inf without one)."""
    obj = placed.obj
    best = float("inf")
    for j in obj.descendants(k):
        if obj.parts[j].class_id not in FIXED_HANDLE_CLASSES:
            continue
        Th = placed.base_T_part(j)
        local_h = Th[:3, :3].T @ (np.asarray(tool_position, dtype=float) - Th[:3, 3])
        best = min(best, _box_distance(local_h, obj.parts[j].extents))
    return best


HAND_GRASP_DEPTH_M = 0.032
"""Where the closed fingertips of the three-finger hand meet on the tool axis, ahead of the
tool point [m] (the hand's geometry, :class:`yoeo_robot.sim.physics.config.HandPhysics`):
a bar anywhere on the axis between the tool point and there is inside the closed hand."""

HELD_FEATURES = ("handle_or_front_edge", "free_edge", "apex", "handle_or_free_edge", "axis")
"""Features the hand closes round (grasp and pull, swing or twist): their grasp error is
measured from the closed hand's axis, tool point to :data:`HAND_GRASP_DEPTH_M` ahead. A
button's face is measured from the tool point."""


def grasp_points(feature: str, base_T_tool: np.ndarray) -> np.ndarray:
    """The base-frame points (N, 3) a grasp ``feature`` is measured from: the tool point, and
    for :data:`HELD_FEATURES` the closed hand's axis ahead of it (every 4 mm)."""
    T = np.asarray(base_T_tool, dtype=float)
    if feature not in HELD_FEATURES:
        return T[:3, 3][None, :]
    depths = np.linspace(0.0, HAND_GRASP_DEPTH_M, 9)
    return T[:3, 3][None, :] + depths[:, None] * T[:3, 2][None, :]


def nearest_part(
    placed: Any, target_class: str, feature: str, tool_position: np.ndarray
) -> tuple[int, float] | None:
    """The true part of ``target_class`` whose grasp ``feature`` lies nearest a base-frame
    tool position (3,) or any of several points (N, 3) (:func:`grasp_points`), and that
    distance [m]; None when the object has no such part."""
    wanted = CLASS_IDS[target_class]
    candidates = [k for k, p in enumerate(placed.obj.parts) if p.class_id == wanted]
    if not candidates:
        return None
    points = np.atleast_2d(np.asarray(tool_position, dtype=float))
    distances = {
        k: min(grasp_feature_distance(placed, k, feature, p) for p in points) for k in candidates
    }
    k = min(distances, key=distances.get)
    return k, distances[k]


def grasp_feature_distance(placed: Any, k: int, feature: str, tool_position: np.ndarray) -> float:
    """Distance [m] of a base-frame tool position from part ``k``'s grasp ``feature`` (at the
    object's current joint values). See :class:`CheckCriteria` for the features."""
    obj = placed.obj
    part = obj.parts[k]
    T = placed.base_T_part(k)
    local = T[:3, :3].T @ (np.asarray(tool_position, dtype=float) - T[:3, 3])
    ex, ey, ez = (float(v) for v in part.extents)
    if feature == "handle_or_front_edge":
        edge = _segment_distance(
            local, np.array([-ex / 2, ey / 2, ez / 2]), np.array([ex / 2, ey / 2, ez / 2])
        )
        best = edge
        return min(best, _handle_distance(placed, k, tool_position))
    if feature == "free_edge":
        return _segment_distance(
            local, np.array([-ex / 2, ey / 2, 0.0]), np.array([ex / 2, ey / 2, 0.0])
        )
    if feature == "apex":
        # the bar's centre line at the top of the arch (the bar is ey thick)
        return float(np.linalg.norm(local - np.array([0.0, 0.0, ez / 2 - ey / 2])))
    if feature == "handle_or_free_edge":
        # a door: its free edge at mid-thickness (y = +ey/2, z = 0) or a handle on it
        best = _segment_distance(
            local, np.array([-ex / 2, ey / 2, 0.0]), np.array([ex / 2, ey / 2, 0.0])
        )
        return min(best, _handle_distance(placed, k, tool_position))
    if feature == "face_centre":
        # a button: the distance across its face from the face centre (how far the tool
        # pushes in along z is the press, measured as the motion)
        return float(np.linalg.norm(local[:2]))
    if feature == "axis":
        # a knob: its rotation axis (the box's z through its centre) inside its box
        return _segment_distance(local, np.array([0.0, 0.0, -ez / 2]), np.array([0.0, 0.0, ez / 2]))
    raise ValueError(
        f"unknown grasp feature {feature!r} (valid: handle_or_front_edge, free_edge, apex, "
        "handle_or_free_edge, face_centre, axis)"
    )


def _find(segments: Sequence[ExecutedSegment], name: str) -> int | None:
    for i, seg in enumerate(segments):
        if seg.name == name:
            return i
    return None


def check_in_sim(
    target_class: str,
    placed: Any,
    segments: Sequence[ExecutedSegment],
    fk: Callable[[np.ndarray], np.ndarray],
) -> SimCheck:
    """Check an executed task against the true articulation (see the module docstring).

    ``placed`` is the simulator's :class:`~yoeo_robot.sim.world.PlacedObject` at capture
    time (left unchanged); ``segments`` the executed plan in order; ``fk`` maps joint angles
    [rad] to ``base_T_tool`` (4,4).
    """
    criteria = CRITERIA.get(target_class)
    if criteria is None:
        return SimCheck(
            None,
            f"no simulated check for {target_class} (checked: {', '.join(CRITERIA)})",
            target_class,
        )
    crit = {
        "grasp_feature": criteria.feature,
        "grasp_tolerance_m": criteria.grasp_tolerance_m,
        "min_motion": criteria.min_motion,
        "max_deviation_m": criteria.max_deviation_m,
        "drive": criteria.drive,
    }
    reach = _find(segments, "reach")
    if reach is None or len(segments[reach].q_measured) == 0:
        return SimCheck(False, "the reach onto the grasp was not executed", target_class,
                        criteria=crit)  # fmt: skip
    points = grasp_points(criteria.feature, fk(segments[reach].q_measured[-1]))
    obj = placed.obj
    nearest = nearest_part(placed, target_class, criteria.feature, points)
    if nearest is None:
        return SimCheck(False, f"the object has no {target_class}", target_class, criteria=crit)
    k, grasp_error = nearest
    part = obj.parts[k]
    joint_kind = "prismatic" if part.joint.joint_type == JointType.prismatic else "revolute"
    base = {
        "target_class": target_class,
        "part_index": k,
        "grasp_error_m": grasp_error,
        "joint_type": joint_kind,
        "criteria": crit,
    }
    start = float(obj.joint_states[k])
    # the hand that moves the part: closed on it at the grasp, or a fist before the approach
    closer = _find(segments, "prepare" if criteria.drive == "press" else "grasp")
    motion = _find(segments, "motion")
    closed = (
        closer is not None
        and segments[closer].closure is not None
        and float(np.min(segments[closer].closure)) > 0.3
    )
    if motion is None or len(segments[motion].q_measured) == 0:
        return SimCheck(False, "the task motion was not executed", joint_start=start, **base)
    tools = np.array([fk(q)[:3, 3] for q in segments[motion].q_measured])
    origin, axis = placed.joint_axis_base(k)
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    lo, hi = float(part.joint.lower), float(part.joint.upper)
    p0 = tools[0]
    if criteria.drive == "press":
        # how deep the tool went beyond the true face along the press axis (+joint)
        T = placed.base_T_part(k)
        face = T[:3, :3] @ np.array([0.0, 0.0, float(part.extents[2]) / 2.0]) + T[:3, 3]
        reached = np.array([fk(q)[:3, 3] for q in segments[reach].q_measured])
        depth = float(np.max((np.vstack([reached, tools]) - face) @ axis))
        along = (tools - p0) @ axis
        lateral = (tools - p0) - np.outer(along, axis)
        deviation = float(np.linalg.norm(lateral, axis=1).max())
        axial = None
        end = float(np.clip(start + max(depth, 0.0), lo, hi)) if closed else start
        travel = end - start
    elif criteria.drive == "twist":
        # the knob turns with the hand: the twist about the true axis of the tool's
        # rotation since the motion's start (swing-twist split of its quaternion)
        from scipy.spatial.transform import Rotation

        rotations = np.array([fk(q)[:3, :3] for q in segments[motion].q_measured])
        quats = Rotation.from_matrix(rotations @ rotations[0].T).as_quat()  # x, y, z, w
        twist = 2.0 * np.arctan2(quats[:, :3] @ axis, quats[:, 3])
        angle = np.unwrap(np.mod(twist + np.pi, 2.0 * np.pi) - np.pi)
        moved = tools - p0
        across = moved - np.outer(moved @ axis, axis)
        deviation = float(np.linalg.norm(across, axis=1).max())
        axial = float(np.abs(moved @ axis).max())
        end = float(np.clip(start + angle[-1], lo, hi)) if closed else start
        travel = abs(end - start)
    elif part.joint.joint_type == JointType.prismatic:
        along = (tools - p0) @ axis
        lateral = (tools - p0) - np.outer(along, axis)
        deviation = float(np.linalg.norm(lateral, axis=1).max())
        axial = None
        end = float(np.clip(start + along[-1], lo, hi)) if closed else start
        travel = end - start
    else:
        r = tools - origin
        r_perp = r - np.outer(r @ axis, axis)
        r0 = r_perp[0]
        angle = np.unwrap(
            np.arctan2(np.cross(np.tile(r0, (len(r_perp), 1)), r_perp) @ axis, r_perp @ r0)
        )
        radius = np.linalg.norm(r_perp, axis=1)
        deviation = float(np.abs(radius - radius[0]).max())
        axial = float(np.abs((tools - p0) @ axis).max())
        end = float(np.clip(start + angle[-1], lo, hi)) if closed else start
        travel = abs(end - start)
    result = {
        **base,
        "motion": travel,
        "deviation_m": deviation,
        "axial_drift_m": axial,
        "joint_start": start,
        "joint_end": end,
    }
    unit = "m" if joint_kind == "prismatic" else "deg"
    shown = travel if unit == "m" else float(np.degrees(travel))
    need = criteria.min_motion if unit == "m" else float(np.degrees(criteria.min_motion))
    failures = []
    if grasp_error > criteria.grasp_tolerance_m:
        failures.append(
            f"grasp {grasp_error * 100:.1f} cm from the true {criteria.feature.replace('_', ' ')} "
            f"of part {k} (tolerance {criteria.grasp_tolerance_m * 100:.0f} cm)"
        )
    if not closed:
        failures.append(
            "the fist was not closed for the press"
            if criteria.drive == "press"
            else "the gripper was not closed during the motion"
        )
    if travel < criteria.min_motion:
        limit = " (joint limit)" if np.isclose(end, hi) or np.isclose(end, lo) else ""
        failures.append(f"moved {shown:.3g} {unit}{limit}, needs {need:.3g} {unit}")
    if deviation > criteria.max_deviation_m:
        what = {"press": "lateral", "twist": "off-axis"}.get(
            criteria.drive, "lateral" if joint_kind == "prismatic" else "radial"
        )
        failures.append(
            f"{what} deviation {deviation * 100:.1f} cm "
            f"(limit {criteria.max_deviation_m * 100:.2g} cm)"
        )
    if failures:
        return SimCheck(False, "; ".join(failures), **result)
    return SimCheck(
        True,
        f"{target_class} {k}: grasp {grasp_error * 100:.1f} cm off, moved {shown:.3g} "
        f"{unit}, deviation {deviation * 100:.1f} cm",
        **result,
    )
