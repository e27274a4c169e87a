"""Articulated objects: a static body and a tree of parts, each with its exact NPCS frame.

Object frame (every category): z up, the object resting on the plane z = 0, its front
facing -y (x to the right of a viewer standing in front of it), the body roughly centred
on the z axis.

Every :class:`Part` stores its mesh in its own canonical (NPCS) frame, the oriented box of
the scene-format spec: origin at the box centre, axes along the box edges, defined on the
part in its rest state (joint value 0), z outward. The joint is given in that frame too
(the class prior of :data:`yoeo_robot.parts.JOINT_PRIORS` scaled by the box extents), so
``object_T_part(q) = object_T_parent(q_parent) @ parent_T_rest @ rest_T_moved(q)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from yoeo_robot.errors import InputError
from yoeo_robot.geometry import invert, make_T, rotation_about
from yoeo_robot.parts import CLASS_NAMES, JOINT_PRIORS, JointType

__all__ = [
    "ArticulatedObject",
    "Joint",
    "ObjectBuilder",
    "Part",
    "sample_joint_state",
]

Color = tuple[int, int, int]


@dataclass(frozen=True)
class Joint:
    """A part's joint, in the part's canonical frame at rest.

    ``origin`` is a point on the axis [m], ``axis`` a unit direction; ``lower``/``upper``
    are the limits of the joint value (rad for revolute, m for prismatic; 0 = rest/closed).
    """

    joint_type: int
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float

    def motion(self, value: float) -> np.ndarray:
        """``rest_T_moved``: the part's motion at joint value ``value`` (4x4, part frame)."""
        if self.joint_type == JointType.revolute:
            R = rotation_about(self.axis, value)
            return make_T(R, self.origin - R @ self.origin)
        if self.joint_type == JointType.prismatic:
            return make_T(None, value * self.axis)
        return np.eye(4)


@dataclass(frozen=True, eq=False)
class Part:
    """One annotated part.

    ``mesh`` is in the part's canonical frame (its box is centred at the origin with edge
    lengths ``extents`` [m] along x, y, z); ``parent`` is -1 for the static body or the index
    of the part it is mounted on (a handle on a drawer); ``parent_T_rest`` places the part's
    rest frame in the parent's canonical frame (or the object frame when ``parent`` is -1).
    """

    name: str
    class_id: int
    mesh: trimesh.Trimesh
    extents: np.ndarray
    parent: int
    parent_T_rest: np.ndarray
    joint: Joint
    color: Color
    closed_probability: float = 0.35

    @property
    def class_name(self) -> str:
        return CLASS_NAMES[int(self.class_id)]

    @property
    def scale(self) -> float:
        """Box diagonal [m] (the NPCS normaliser)."""
        return float(np.linalg.norm(self.extents))


def sample_joint_state(
    part: Part, rng: np.random.Generator, closed_probability: float | None = None
) -> float:
    """A realistic joint value for ``part`` within its limits.

    Closed (0) with the part's ``closed_probability`` (or the one given, for every part) for
    doors, drawers, lids and buttons; knobs turn anywhere in range; bucket handles mostly lie
    folded on either side or stand.
    """
    lo, hi = part.joint.lower, part.joint.upper
    if part.joint.joint_type == JointType.fixed or hi <= lo:
        return 0.0
    if part.class_id == 9:
        pick = rng.random()
        if pick < 0.45:
            side = hi if rng.random() < 0.5 else lo
            return float(side * rng.uniform(0.85, 1.0))
        if pick < 0.7:
            return float(np.clip(rng.normal(0.0, 0.1), lo, hi))
        return float(rng.uniform(lo, hi))
    if part.class_id == 8:
        return float(rng.uniform(lo, hi))
    closed = part.closed_probability if closed_probability is None else closed_probability
    if rng.random() < closed:
        return float(np.clip(0.0, lo, hi))
    if part.class_id == 5:
        return float(hi * rng.uniform(0.08, 1.0))
    return float(rng.uniform(max(lo, 0.0) + 0.05 * (hi - lo), hi))


class ArticulatedObject:
    """A procedural articulated object in its object frame (see the module docstring).

    ``body`` is the static geometry (background for labels, but part of the object);
    ``parts`` are the annotated parts in parent-before-child order.
    """

    def __init__(
        self,
        category: str,
        body: trimesh.Trimesh,
        parts: Sequence[Part],
        body_color: Color,
        params: dict[str, Any] | None = None,
    ) -> None:
        self.category = category
        self.body = body
        self.parts: list[Part] = list(parts)
        self.body_color = body_color
        self.params: dict[str, Any] = dict(params or {})
        self._states = np.zeros(len(self.parts))
        for k, part in enumerate(self.parts):
            if part.parent >= k:
                raise ValueError(f"part {k} ({part.name}) has parent {part.parent}: not before it")

    # ----- joint states -------------------------------------------------------------
    @property
    def joint_states(self) -> np.ndarray:
        """Current joint values (K,) [rad or m from rest]."""
        return self._states.copy()

    def _check_index(self, k: int) -> None:
        if not 0 <= k < len(self.parts):
            raise InputError(
                f"part index {k} out of range [0, {len(self.parts) - 1}] "
                f"for this {self.category} with {len(self.parts)} parts",
                key="part",
            )

    def set_joint_state(self, k: int, value: float, *, clip: bool = False) -> float:
        """Set part ``k``'s joint value [rad or m]; returns the value set.

        Outside the limits it raises :class:`InputError` unless ``clip`` is True.
        """
        self._check_index(k)
        joint = self.parts[k].joint
        value = float(value)
        if not np.isfinite(value):
            raise InputError(f"part {k} ({self.parts[k].name}): joint value {value} is not finite")
        lo, hi = joint.lower, joint.upper
        if clip:
            value = float(np.clip(value, lo, hi))
        elif value < lo - 1e-9 or value > hi + 1e-9:
            raise InputError(
                f"part {k} ({self.parts[k].name}): joint value {value:.6g} outside its limits "
                f"[{lo:.6g}, {hi:.6g}]",
                key="joint_state",
            )
        self._states[k] = float(np.clip(value, lo, hi))
        return float(self._states[k])

    def set_joint_states(self, values: Sequence[float]) -> None:
        """Set every joint value (K,) at once (checked against the limits)."""
        values = np.asarray(values, dtype=float).reshape(-1)
        if len(values) != len(self.parts):
            raise InputError(
                f"got {len(values)} joint values for {len(self.parts)} parts", key="joint_state"
            )
        for k, value in enumerate(values):
            self.set_joint_state(k, float(value))

    def reset(self) -> None:
        """Every joint back to rest (0)."""
        self._states[:] = 0.0

    def sample_joint_states(
        self, rng: np.random.Generator, closed_probability: float | None = None
    ) -> np.ndarray:
        """Draw a realistic joint value for every part (see :func:`sample_joint_state`)."""
        for k, part in enumerate(self.parts):
            self._states[k] = sample_joint_state(part, rng, closed_probability)
        return self.joint_states

    # ----- poses ----------------------------------------------------------------------
    def _poses(self) -> list[np.ndarray]:
        poses: list[np.ndarray] = []
        for k, part in enumerate(self.parts):
            base = np.eye(4) if part.parent < 0 else poses[part.parent]
            poses.append(base @ part.parent_T_rest @ part.joint.motion(self._states[k]))
        return poses

    def part_pose(self, k: int) -> np.ndarray:
        """``object_T_part``: part ``k``'s canonical frame at the current joint values (4x4)."""
        self._check_index(k)
        return self._poses()[k]

    def part_poses(self) -> list[np.ndarray]:
        """``object_T_part`` of every part at the current joint values."""
        return self._poses()

    def joint_frame(self, k: int) -> np.ndarray:
        """``object_T_joint``: part ``k``'s rest frame placed by its parent's current pose."""
        self._check_index(k)
        part = self.parts[k]
        base = np.eye(4) if part.parent < 0 else self._poses()[part.parent]
        return base @ part.parent_T_rest

    def joint_world(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Part ``k``'s joint axis in the object frame at the current state.

        Returns (origin [m], unit direction); both are zero for a fixed part.
        """
        self._check_index(k)
        part = self.parts[k]
        if part.joint.joint_type == JointType.fixed:
            return np.zeros(3), np.zeros(3)
        T = self.joint_frame(k)
        origin = T[:3, :3] @ part.joint.origin + T[:3, 3]
        axis = T[:3, :3] @ part.joint.axis
        return origin, axis / np.linalg.norm(axis)

    def children(self, k: int) -> list[int]:
        """Indices of the parts mounted directly on part ``k``."""
        return [j for j, p in enumerate(self.parts) if p.parent == k]

    def descendants(self, k: int) -> list[int]:
        """Indices of every part that moves with part ``k`` (children, grandchildren ...)."""
        out: list[int] = []
        for j, p in enumerate(self.parts):
            if p.parent == k or p.parent in out:
                out.append(j)
        return out

    # ----- geometry -------------------------------------------------------------------
    def part_mesh(self, k: int) -> trimesh.Trimesh:
        """Part ``k``'s mesh in the object frame at the current state."""
        mesh = self.parts[k].mesh.copy()
        mesh.apply_transform(self.part_pose(k))
        return mesh

    def mesh(self) -> trimesh.Trimesh:
        """The whole object (body and every part) at the current state, object frame."""
        poses = self._poses()
        meshes = [self.body]
        for part, pose in zip(self.parts, poses, strict=True):
            m = part.mesh.copy()
            m.apply_transform(pose)
            meshes.append(m)
        return trimesh.util.concatenate(meshes)

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds (2,3) of the whole object at the current state [m]."""
        return self.mesh().bounds

    @property
    def classes(self) -> set[int]:
        """Class ids of the parts this object has."""
        return {int(p.class_id) for p in self.parts}

    def copy(self) -> ArticulatedObject:
        """A copy with its own joint values (meshes are shared and never modified)."""
        out = ArticulatedObject(self.category, self.body, self.parts, self.body_color, self.params)
        out._states = self._states.copy()
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary: category, shape parameters, parts with joints and limits."""
        return {
            "category": self.category,
            "params": self.params,
            "parts": [
                {
                    "name": p.name,
                    "class_id": int(p.class_id),
                    "class_name": p.class_name,
                    "parent": int(p.parent),
                    "joint_type": int(p.joint.joint_type),
                    "limits": [float(p.joint.lower), float(p.joint.upper)],
                    "state": float(s),
                    "extents": [float(e) for e in p.extents],
                }
                for p, s in zip(self.parts, self._states, strict=True)
            ],
        }


@dataclass
class _PartSpec:
    name: str
    class_id: int
    mesh_local: trimesh.Trimesh
    extents: np.ndarray
    object_T_rest: np.ndarray
    parent: int
    limits: tuple[float, float]
    color: Color
    closed_probability: float


@dataclass
class ObjectBuilder:
    """Collects body meshes and parts built in the object frame at rest, then freezes them.

    Parts are given as meshes in the object frame (every joint at rest) plus the rotation
    ``R`` whose columns are the part's canonical x, y, z axes in the object frame; the box
    (centre and extents) is then the exact bounding box of the mesh along those axes.
    ``wide`` asks the category builders for the wide variety (more door sides, part
    styles and broader sizes; see :func:`yoeo_robot.synth.objects.generate_object`).
    """

    category: str
    body_meshes: list[trimesh.Trimesh] = field(default_factory=list)
    specs: list[_PartSpec] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    body_color: Color = (200, 200, 200)
    wide: bool = False

    def add_body(self, *meshes: trimesh.Trimesh) -> None:
        self.body_meshes.extend(meshes)

    def add_part(
        self,
        class_id: int,
        name: str,
        meshes: Sequence[trimesh.Trimesh],
        R: np.ndarray,
        *,
        parent: int = -1,
        limits: tuple[float, float] = (0.0, 0.0),
        color: Color = (180, 180, 180),
        closed_probability: float = 0.35,
    ) -> int:
        """Add a part; returns its index. ``R`` columns: canonical x, y, z (object frame)."""
        R = np.asarray(R, dtype=float)
        if abs(np.linalg.det(R) - 1.0) > 1e-9 or np.abs(R.T @ R - np.eye(3)).max() > 1e-9:
            raise ValueError(f"part {name}: axes are not a right-handed rotation")
        if parent >= len(self.specs):
            raise ValueError(f"part {name}: parent {parent} does not exist yet")
        mesh = trimesh.util.concatenate(list(meshes)) if len(meshes) > 1 else meshes[0].copy()
        local = mesh.vertices @ R
        lo, hi = local.min(axis=0), local.max(axis=0)
        centre_local = (lo + hi) / 2.0
        extents = hi - lo
        mesh_local = trimesh.Trimesh(
            vertices=local - centre_local, faces=mesh.faces.copy(), process=False
        )
        self.specs.append(
            _PartSpec(
                name=name,
                class_id=int(class_id),
                mesh_local=mesh_local,
                extents=extents,
                object_T_rest=make_T(R, R @ centre_local),
                parent=parent,
                limits=(float(limits[0]), float(limits[1])),
                color=color,
                closed_probability=closed_probability,
            )
        )
        return len(self.specs) - 1

    def _scaled(self, scale: float) -> ObjectBuilder:
        """A copy of this builder with everything scaled by ``scale`` about the origin."""
        body = []
        for mesh in self.body_meshes:
            m = mesh.copy()
            m.apply_scale(scale)
            body.append(m)
        specs = []
        for spec in self.specs:
            T = spec.object_T_rest.copy()
            T[:3, 3] *= scale
            prismatic = JOINT_PRIORS[spec.class_id].joint_type == JointType.prismatic
            limits = (spec.limits[0] * scale, spec.limits[1] * scale) if prismatic else spec.limits
            mesh_local = trimesh.Trimesh(
                vertices=spec.mesh_local.vertices * scale,
                faces=spec.mesh_local.faces,
                process=False,
            )
            specs.append(
                _PartSpec(
                    name=spec.name,
                    class_id=spec.class_id,
                    mesh_local=mesh_local,
                    extents=spec.extents * scale,
                    object_T_rest=T,
                    parent=spec.parent,
                    limits=limits,
                    color=spec.color,
                    closed_probability=spec.closed_probability,
                )
            )
        params = {**self.params, "scale": scale}
        return ObjectBuilder(self.category, body, specs, params, self.body_color, self.wide)

    def object_T_rest(self, k: int) -> np.ndarray:
        """Part ``k``'s canonical frame at rest in the object frame (4x4)."""
        return self.specs[k].object_T_rest

    def extents(self, k: int) -> np.ndarray:
        return self.specs[k].extents

    def build(self, scale: float = 1.0) -> ArticulatedObject:
        """Freeze into an :class:`ArticulatedObject` (joints from the class priors).

        ``scale`` first scales the whole object about the origin (every mesh, box and
        prismatic limit; angles are kept). The whole object is then shifted so that, at
        rest, its footprint is centred on the z axis and its lowest point lies on z = 0.
        """
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be > 0, got {scale}")
        if scale != 1.0:
            return self._scaled(float(scale)).build()
        points = [m.vertices for m in self.body_meshes]
        for spec in self.specs:
            T = spec.object_T_rest
            points.append(spec.mesh_local.vertices @ T[:3, :3].T + T[:3, 3])
        allv = np.vstack(points)
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        shift = np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
        body = trimesh.util.concatenate(self.body_meshes)
        body.apply_translation(shift)
        rest = [make_T(None, shift) @ spec.object_T_rest for spec in self.specs]
        params = {**self.params, "recentred_by_m": [float(v) for v in shift]}
        if self.wide:
            params["variety"] = "wide"
        parts = []
        for spec, object_T_rest in zip(self.specs, rest, strict=True):
            prior = JOINT_PRIORS[spec.class_id]
            joint_type = int(prior.joint_type)
            lo, hi = spec.limits if joint_type != JointType.fixed else (0.0, 0.0)
            joint = Joint(
                joint_type=joint_type,
                origin=np.asarray(prior.origin_extent, dtype=float) * spec.extents,
                axis=np.asarray(prior.axis, dtype=float),
                lower=lo,
                upper=hi,
            )
            if spec.parent < 0:
                parent_T_rest = object_T_rest
            else:
                parent_T_rest = invert(rest[spec.parent]) @ object_T_rest
            parts.append(
                Part(
                    name=spec.name,
                    class_id=spec.class_id,
                    mesh=spec.mesh_local,
                    extents=spec.extents,
                    parent=spec.parent,
                    parent_T_rest=parent_T_rest,
                    joint=joint,
                    color=spec.color,
                    closed_probability=spec.closed_probability,
                )
            )
        return ArticulatedObject(self.category, body, parts, self.body_color, params)
