"""From a task policy and the detected parts to tool poses in the robot base frame.

The target is the highest-scoring part of the task's class (or an explicit index). The grasp
point, the approach and closing directions, the pre-grasp and the motion are taken from the
task file (target NPCS-box frame) and mapped through the part's pose; the joint (axis and a
point on it) comes from the part, or from the class prior when the part has none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yoeo_robot.errors import InputError
from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import CLASS_IDS, CLASS_NAMES, JointType, PartEstimate
from yoeo_robot.planning.paths import CartesianPath, PathConfig, arc_path, line_path
from yoeo_robot.planning.task import GraspSpec, TaskSpec

__all__ = [
    "TaskPoses",
    "choose_target",
    "find_handle",
    "grasp_frame",
    "resolve_task_poses",
]


@dataclass(frozen=True)
class TaskPoses:
    """The task's poses in the base frame (``base_T_tool`` 4x4 each).

    Attributes:
        target_index: index of the target in the parts list.
        handle_index: index of the handle grasped instead, or ``None``.
        grasp: tool pose at the grasp.
        pre_grasp: ``pre_grasp_m`` back along the approach.
        motion: the path of the tool while moving the part (starts at ``grasp``).
        retreat: ``retreat_m`` back from the motion's last pose along its approach.
        joint_type, joint_axis, joint_origin: the part's joint (base frame, unit axis) used.
        angle_rad: signed arc angle about the joint axis (0 for a line).
    """

    target_index: int
    handle_index: int | None
    grasp: np.ndarray
    pre_grasp: np.ndarray
    motion: CartesianPath
    retreat: np.ndarray
    joint_type: int
    joint_axis: np.ndarray
    joint_origin: np.ndarray
    angle_rad: float


def choose_target(task: TaskSpec, parts: list[PartEstimate], index: int | None = None) -> int:
    """Index of the part the task acts on.

    ``index`` (into ``parts``) picks one explicitly; it must be of the task's class.
    Otherwise the highest-scoring part of the class wins. Raises :class:`InputError` when
    there is none (listing the detected classes) or the index is wrong.
    """
    wanted = CLASS_IDS[task.target_class]
    candidates = [i for i, p in enumerate(parts) if int(p.class_id) == wanted]
    if index is not None:
        if not 0 <= index < len(parts):
            raise InputError(
                f"part index {index} out of range: {len(parts)} part(s) detected", key="part_index"
            )
        if int(parts[index].class_id) != wanted:
            raise InputError(
                f"part {index} is a {parts[index].class_name}, the task {task.name!r} needs a "
                f"{task.target_class} (those are at indices {candidates or 'none'})",
                key="part_index",
            )
        return index
    if not candidates:
        counts: dict[str, int] = {}
        for p in parts:
            counts[p.class_name] = counts.get(p.class_name, 0) + 1
        seen = ", ".join(f"{n} {name}" for name, n in sorted(counts.items())) or "no part at all"
        raise InputError(
            f"task {task.name!r} needs a {task.target_class}; found {seen}", key="parts"
        )
    return max(candidates, key=lambda i: float(parts[i].score))


def find_handle(task: TaskSpec, parts: list[PartEstimate], target_index: int) -> int | None:
    """Index of the best handle on the target's +z face (or ``task.handle.faces``) per
    ``task.handle``, or ``None``."""
    if task.handle is None:
        return None
    target = parts[target_index]
    R = np.asarray(target.R, dtype=float)
    half = np.asarray(target.extents, dtype=float) / 2.0
    classes = {CLASS_IDS[name] for name in task.handle.classes}
    best: int | None = None
    for i, part in enumerate(parts):
        if i == target_index or int(part.class_id) not in classes:
            continue
        local = R.T @ (np.asarray(part.t, dtype=float) - np.asarray(target.t, dtype=float))
        if task.handle.faces is None:
            near_face = abs(local[2] - half[2]) <= task.handle.max_face_distance_m
            inside = np.all(np.abs(local[:2]) <= half[:2] + task.handle.face_margin_m)
        else:
            axis = int(np.argmax(np.abs(local) / np.maximum(half, 1e-6)))
            sign = 1.0 if local[axis] >= 0 else -1.0
            face = f"{'+' if sign > 0 else '-'}{'xyz'[axis]}"
            others = [k for k in range(3) if k != axis]
            near_face = face in task.handle.faces and (
                abs(sign * local[axis] - half[axis]) <= task.handle.max_face_distance_m
            )
            inside = np.all(np.abs(local[others]) <= half[others] + task.handle.face_margin_m)
        if near_face and inside and (best is None or part.score > parts[best].score):
            best = i
    return best


def grasp_frame(
    spec: GraspSpec, target: PartEstimate, holder: PartEstimate | None = None
) -> np.ndarray:
    """``base_T_tool`` (4,4) of a grasp.

    The point is in ``holder``'s box (the target when ``None``); approach and closing are in
    the target's frame. Tool z = approach (``approach_from_face``: toward the target face the
    holder stands on), tool x = closing made orthogonal to it.
    """
    holder = target if holder is None else holder
    R_t = np.asarray(target.R, dtype=float)
    R_h = np.asarray(holder.R, dtype=float)
    point = np.asarray(spec.point) * np.asarray(holder.extents, dtype=float)
    offset = spec.offset_m
    if spec.level_offset_m is not None and abs(float(R_h[2, 2])) < np.sin(
        np.radians(spec.level_within_deg)
    ):
        offset = spec.level_offset_m  # the box's z lies level (base frame: z up)
    point = R_h @ (point + np.asarray(offset)) + np.asarray(holder.t, dtype=float)
    z = R_t @ np.asarray(spec.approach)
    x = R_t @ np.asarray(spec.closing)
    if spec.approach_from_face and holder is not target:
        z = -_face_normal_nearest(target, np.asarray(holder.t, dtype=float))
    if spec.face_clearance_m is not None:
        point = point - _face_shortfall(target, point, z, spec.face_clearance_m) * z
    if spec.closing_across_bar and CLASS_NAMES[int(holder.class_id)] == "line_fixed_handle":
        across = np.cross(z, R_h[:, 0])
        if np.linalg.norm(across) > 1e-6:
            across /= np.linalg.norm(across)
            x = across if across @ x >= 0 else -across
    x = x - (x @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = _closing_along_face(target, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = point
    return T


def _closing_along_face(target: PartEstimate, approach: np.ndarray) -> np.ndarray:
    """A closing axis across ``approach`` when the task's runs along it (a handle on another
    face than the task's usual one, e.g. a round knob on a lid's free edge): the target axis
    across the approach along which the target is longest, so the fingers close beside the
    handle along the face, not over the face's edges (on a lid's edge: along the hinge, no
    finger pressed under the lid against the box's wall)."""
    R = np.asarray(target.R, dtype=float)
    extents = np.asarray(target.extents, dtype=float)
    along = np.abs(R.T @ approach)
    across = np.flatnonzero(along < 0.5)
    k = int(across[np.argmax(extents[across])]) if len(across) else int(np.argmin(along))
    return R[:, k] - (R[:, k] @ approach) * approach


def _face_normal_nearest(target: PartEstimate, point: np.ndarray) -> np.ndarray:
    """The outward normal (base frame) of the target box's face nearest ``point``, by the
    point's offset from the centre in units of the half extents (a handle on a lid's top
    or on its front edge)."""
    R = np.asarray(target.R, dtype=float)
    half = np.maximum(np.asarray(target.extents, dtype=float) / 2.0, 1e-6)
    local = R.T @ (np.asarray(point, dtype=float) - np.asarray(target.t, dtype=float))
    axis = int(np.argmax(np.abs(local) / half))
    return R[:, axis] * (1.0 if local[axis] >= 0 else -1.0)


def _face_shortfall(
    target: PartEstimate, point: np.ndarray, approach: np.ndarray, clearance_m: float
) -> float:
    """How much nearer than ``clearance_m`` ``point`` stands to the target's face that
    ``approach`` runs into (the box face whose outward normal is most against it) [m];
    0 when it stands far enough."""
    R = np.asarray(target.R, dtype=float)
    half = np.asarray(target.extents, dtype=float) / 2.0
    along = R.T @ approach
    axis = int(np.argmax(np.abs(along)))
    sign = -1.0 if along[axis] > 0 else 1.0  # the face's outward normal opposes the approach
    local = R.T @ (np.asarray(point, dtype=float) - np.asarray(target.t, dtype=float))
    distance = sign * local[axis] - half[axis]
    return max(0.0, float(clearance_m) - distance) / max(abs(float(along[axis])), 1e-6)


def _joint(target: PartEstimate) -> tuple[int, np.ndarray, np.ndarray]:
    part = target
    if part.joint_axis is None or part.joint_origin is None or part.joint_type == 0:
        part = part.with_prior_joint()
    axis = np.asarray(part.joint_axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if part.joint_type != int(JointType.fixed) and norm < 1e-9:
        raise InputError(f"{part.class_name} part has a zero joint axis", key="joint_axis")
    return int(part.joint_type), axis / max(norm, 1e-12), np.asarray(part.joint_origin, float)


def _translated(T: np.ndarray, offset: np.ndarray) -> np.ndarray:
    out = np.array(T, dtype=float)
    out[:3, 3] += offset
    return out


def resolve_task_poses(
    task: TaskSpec,
    parts: list[PartEstimate],
    target_index: int,
    *,
    flip: bool = False,
    yaw_rad: float = 0.0,
    path_config: PathConfig = PathConfig(),
) -> TaskPoses:
    """All tool poses of the task on ``parts[target_index]`` (parts in the base frame).

    ``flip`` turns the hand 180 deg about the approach axis (the same grasp with the fingers
    swapped), an alternative when the first is out of reach; ``yaw_rad`` turns the grasp
    about the vertical through its point (the fingers still across a level bar, the wrist
    beside the pull's line).
    """
    target = parts[target_index]
    handle_index = find_handle(task, parts, target_index)
    if handle_index is not None and task.handle is not None:
        grasp = grasp_frame(task.handle.grasp, target, parts[handle_index])
    else:
        grasp = grasp_frame(task.grasp, target)
    if flip:
        grasp = grasp @ np.diag([-1.0, -1.0, 1.0, 1.0])
    if yaw_rad:
        grasp = grasp.copy()
        grasp[:3, :3] = rotation_about(np.array([0.0, 0.0, 1.0]), yaw_rad) @ grasp[:3, :3]
    approach = grasp[:3, 2]
    pre_grasp = _translated(grasp, -task.pre_grasp_m * approach)
    joint_type, axis, origin = _joint(target)
    motion = task.motion
    angle = 0.0
    if motion.type == "line":
        if motion.axis == "joint":
            if joint_type != int(JointType.prismatic):
                raise InputError(
                    f"task {task.name!r} moves along the joint axis but a {target.class_name} "
                    "has no prismatic joint (give motion.axis as a vector)",
                    key="motion.axis",
                )
            direction = axis
        else:
            direction = np.asarray(target.R, dtype=float) @ np.asarray(motion.axis)
        path = line_path(grasp, direction, float(motion.distance_m), path_config)
    else:
        if joint_type != int(JointType.revolute):
            raise InputError(
                f"task {task.name!r} turns about a hinge but a {target.class_name} has no "
                "revolute joint",
                key="motion.type",
            )
        angle = float(np.radians(motion.angle_deg))
        if motion.direction == "negative":
            angle = -angle
        elif motion.direction == "up":
            lift = np.cross(axis, grasp[:3, 3] - origin)[2]
            angle = angle if lift >= -1e-9 else -angle
        path = arc_path(grasp, origin, axis, angle, path_config)
    release = path.poses[-1]
    retreat = _translated(release, -task.retreat_m * release[:3, 2])
    return TaskPoses(
        target_index=target_index,
        handle_index=handle_index,
        grasp=grasp,
        pre_grasp=pre_grasp,
        motion=path,
        retreat=retreat,
        joint_type=joint_type,
        joint_axis=axis,
        joint_origin=origin,
        angle_rad=angle,
    )
