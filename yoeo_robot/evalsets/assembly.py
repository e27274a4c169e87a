"""Putting an evaluation object together: parts stated physically, frames checked.

An object is built in its object frame (z up, resting on z = 0, front facing -y, x to the
right of a viewer in front), every joint at rest. A part is given as meshes in that frame,
its canonical axes (x and z; y = z × x), and its joint as the mechanism it is: a
:class:`Hinge` (a line in the object frame; a positive turn about its direction opens the
part) or a :class:`Slide` (the direction the part moves when opened or pressed).

:meth:`Assembly.build` derives each part's box (the tight box of its meshes along its
axes), expresses the stated joint in that box, and refuses a part whose joint is not the
one the scene-format spec prescribes for its class (the axis, and the line it passes
through, in box terms). The result is the renderer's
:class:`~yoeo_robot.synth.articulated.ArticulatedObject`: only the data type and the
renderer are shared with the training family, never its builders.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from yoeo_robot.evalsets.meshes import merge
from yoeo_robot.geometry import invert, make_T
from yoeo_robot.parts import CLASS_NAMES, JOINT_PRIORS, JointType
from yoeo_robot.synth.articulated import ArticulatedObject, Joint, Part

__all__ = ["Assembly", "Hinge", "Slide", "frame_from_xz", "sample_states"]

Color = tuple[int, int, int]
_TOL = 1e-7


@dataclass(frozen=True)
class Hinge:
    """A revolute joint: the line through ``point`` along ``direction`` (object frame at
    rest, m); turning the part positively about ``direction`` opens it."""

    point: tuple[float, float, float]
    direction: tuple[float, float, float]


@dataclass(frozen=True)
class Slide:
    """A prismatic joint: the part moves along ``direction`` (object frame) as it opens
    (drawers, lids) or as it is pressed (buttons)."""

    direction: tuple[float, float, float]


def frame_from_xz(x: Sequence[float], z: Sequence[float]) -> np.ndarray:
    """The rotation whose columns are (x, z × x, z); ``x`` and ``z`` must be orthogonal."""
    xa = np.asarray(x, dtype=float)
    za = np.asarray(z, dtype=float)
    xa, za = xa / np.linalg.norm(xa), za / np.linalg.norm(za)
    if abs(float(xa @ za)) > 1e-9:
        raise ValueError(f"axes x {xa} and z {za} are not orthogonal")
    return np.column_stack([xa, np.cross(za, xa), za])


@dataclass
class _Spec:
    class_id: int
    name: str
    mesh: trimesh.Trimesh
    R: np.ndarray
    parent: int
    joint: Hinge | Slide | None
    limits: tuple[float, float]
    color: Color
    style: str


@dataclass
class Assembly:
    """Body meshes and parts of one object (object frame, at rest), then :meth:`build`."""

    category: str
    body_color: Color = (190, 190, 190)
    params: dict[str, Any] = field(default_factory=dict)
    hinge_tolerance: float = 0.0
    """How far a revolute joint's line may pass from the spec's line, as a fraction of the
    part's box diagonal. 0 (this family's own builders): exactly on it (1 um). Models made
    by others (:mod:`.mujoco_objects`) keep their measured hinge, which sits a little off
    the box edge (a pin beside the panel); the axis direction is always exact."""
    _body: list[trimesh.Trimesh] = field(default_factory=list)
    _specs: list[_Spec] = field(default_factory=list)

    def add_body(self, *meshes: trimesh.Trimesh) -> None:
        """Static geometry: part of the object, labelled as no part."""
        self._body.extend(meshes)

    def add_part(
        self,
        class_id: int,
        name: str,
        meshes: Sequence[trimesh.Trimesh],
        x_axis: Sequence[float],
        z_axis: Sequence[float],
        *,
        joint: Hinge | Slide | None = None,
        limits: tuple[float, float] = (0.0, 0.0),
        parent: int = -1,
        color: Color = (160, 160, 160),
        style: str = "",
    ) -> int:
        """Add a part (meshes in the object frame at rest); returns its index.

        ``limits`` are the joint's range [rad or m], 0 = closed or at rest.
        """
        if class_id not in CLASS_NAMES or class_id == 0:
            raise ValueError(f"part {name}: unknown class id {class_id}")
        if not -1 <= parent < len(self._specs):
            raise ValueError(f"part {name}: parent {parent} is not an earlier part")
        self._specs.append(
            _Spec(
                class_id=int(class_id),
                name=name,
                mesh=merge(meshes),
                R=frame_from_xz(x_axis, z_axis),
                parent=parent,
                joint=joint,
                limits=(float(limits[0]), float(limits[1])),
                color=color,
                style=style,
            )
        )
        return len(self._specs) - 1

    def _box(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        spec = self._specs[k]
        local = np.asarray(spec.mesh.vertices) @ spec.R
        lo, hi = local.min(axis=0), local.max(axis=0)
        return spec.R @ ((lo + hi) / 2.0), hi - lo

    def rest_pose(self, k: int) -> np.ndarray:
        """``object_T_part`` of part ``k`` at rest (before :meth:`build` recentres)."""
        centre, _ = self._box(k)
        return make_T(self._specs[k].R, centre)

    def extents(self, k: int) -> np.ndarray:
        """Part ``k``'s box extents along its own x, y, z [m]."""
        return self._box(k)[1]

    def _joint(self, k: int, centre: np.ndarray, extents: np.ndarray) -> Joint:
        spec = self._specs[k]
        prior = JOINT_PRIORS[spec.class_id]
        where = f"{self.category} part {spec.name} ({CLASS_NAMES[spec.class_id]})"
        lo, hi = spec.limits
        if prior.joint_type == JointType.fixed:
            if spec.joint is not None:
                raise ValueError(f"{where}: the class is fixed, got a {type(spec.joint).__name__}")
            return Joint(int(JointType.fixed), np.zeros(3), np.zeros(3), 0.0, 0.0)
        want = Hinge if prior.joint_type == JointType.revolute else Slide
        if not isinstance(spec.joint, want):
            raise ValueError(f"{where}: needs a {want.__name__}, got {spec.joint!r}")
        if not lo <= 0.0 <= hi or hi <= lo:
            raise ValueError(f"{where}: limits {spec.limits} do not bracket the rest state 0")
        axis = spec.R.T @ np.asarray(spec.joint.direction, dtype=float)
        axis /= np.linalg.norm(axis)
        if np.abs(axis - np.asarray(prior.axis)).max() > _TOL:
            raise ValueError(
                f"{where}: joint axis {np.round(axis, 6)} in the box, spec {prior.axis}"
            )
        if isinstance(spec.joint, Slide):
            return Joint(int(JointType.prismatic), np.zeros(3), axis, lo, hi)
        origin = spec.R.T @ (np.asarray(spec.joint.point, dtype=float) - centre)
        off = origin - np.asarray(prior.origin_extent) * extents
        allowed = max(1e-6, self.hinge_tolerance * float(np.linalg.norm(extents)))
        if np.linalg.norm(off - (off @ axis) * axis) > allowed:
            raise ValueError(
                f"{where}: hinge line through {np.round(origin, 5)} in the box, the spec's "
                f"passes through {np.asarray(prior.origin_extent) * extents}"
            )
        return Joint(int(JointType.revolute), origin, axis, lo, hi)

    def build(self) -> ArticulatedObject:
        """Freeze into an :class:`ArticulatedObject`, shifted so that at rest its footprint
        is centred on the z axis and its lowest point lies on z = 0.

        Raises ``ValueError`` for a part whose joint does not follow the spec.
        """
        if not self._body:
            raise ValueError(f"{self.category}: no body")
        boxes = [self._box(k) for k in range(len(self._specs))]
        points = [m.vertices for m in self._body] + [s.mesh.vertices for s in self._specs]
        allv = np.vstack(points)
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        shift = np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
        body = merge(self._body)
        body.apply_translation(shift)
        rests = [make_T(s.R, c + shift) for s, (c, _) in zip(self._specs, boxes, strict=True)]
        parts = []
        for k, (spec, (centre, extents)) in enumerate(zip(self._specs, boxes, strict=True)):
            local = (np.asarray(spec.mesh.vertices) - centre) @ spec.R
            mesh = trimesh.Trimesh(vertices=local, faces=np.asarray(spec.mesh.faces), process=False)
            parent_T_rest = rests[k] if spec.parent < 0 else invert(rests[spec.parent]) @ rests[k]
            parts.append(
                Part(
                    name=spec.name,
                    class_id=spec.class_id,
                    mesh=mesh,
                    extents=extents,
                    parent=spec.parent,
                    parent_T_rest=parent_T_rest,
                    joint=self._joint(k, centre, extents),
                    color=spec.color,
                )
            )
        params = {
            **self.params,
            "styles": {s.name: s.style for s in self._specs if s.style},
            "recentred_by_m": [float(v) for v in shift],
        }
        return ArticulatedObject(self.category, body, parts, self.body_color, params)


def sample_states(obj: ArticulatedObject, rng: np.random.Generator) -> np.ndarray:
    """Set every joint of ``obj`` to a random state of this family's own distribution.

    Doors, lids and drawers: closed three times in ten, else anywhere from a crack to the
    limit; buttons: at rest, or part way in one time in four; knobs: anywhere in range;
    bucket-style handles: folded toward either limit, standing, or anywhere.
    """
    values = np.zeros(len(obj.parts))
    for k, part in enumerate(obj.parts):
        lo, hi = part.joint.lower, part.joint.upper
        if part.joint.joint_type == JointType.fixed or hi <= lo:
            continue
        cid = part.class_id
        if cid == 8:
            values[k] = rng.uniform(lo, hi)
        elif cid == 3:
            values[k] = rng.uniform(0.0, hi) if rng.random() < 0.25 else 0.0
        elif cid == 9:
            r = rng.random()
            if r < 0.4:
                values[k] = (lo if rng.random() < 0.5 else hi) * rng.uniform(0.8, 1.0)
            elif r < 0.6:
                values[k] = 0.0
            else:
                values[k] = rng.uniform(lo, hi)
        elif rng.random() >= 0.3:
            values[k] = hi * rng.uniform(0.06, 1.0)
    obj.set_joint_states(values)
    return obj.joint_states
