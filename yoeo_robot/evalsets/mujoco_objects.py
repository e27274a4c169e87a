"""Evaluation objects made by other people: articulated MuJoCo models from registry packages.

The models that ``gymnasium-robotics`` (Franka Kitchen), ``robosuite`` and ``metaworld``
ship, labelled body by body with the GAPartNet classes of the scene-format spec. They are
optional (``pip install --no-deps gymnasium-robotics robosuite metaworld``, or the
``evalmodels`` extra): only the packages' MJCF and mesh files are read (see
:mod:`.mujoco_geoms`), the packages are never imported, nothing is downloaded, and no
asset is copied into this repository.

Each :class:`MujocoObject` is a table: which bodies (by the body its joint moves) and
which of their geoms (by mesh, primitive type, material or name) make each part, the
part's class, the part it is mounted on, and which end of the joint's range is closed.
:func:`build_mujoco_object` poses the model with every labelled joint closed and every
other joint (a sliding cabinet door, a window sash, a light switch, burners) at a random
value inside its range, frozen into the body; draws a uniform scale; turns the model so
that its front faces -y; and hands the parts to :class:`.assembly.Assembly`, which makes
the spec's boxes and checks each joint against its class.

Canonical frames are derived from the joint and the part's geometry, as the spec says:

- hinge_door, hinge_lid: x along the hinge, signed so that opening is a positive turn;
  y from the hinge line toward the part's centroid (the free edge), snapped to the model
  axis it lies along; z = x × y, which is then the side the free edge swings to: the
  outer face. The hinge line is the model's own joint, which may sit a little off the box
  edge (a pin beside the panel): kept as measured, within 8 % of the box diagonal.
- slider_drawer: z = the pull direction; x = up × z (horizontal), so y is up.
- slider_button: z = against the pressing direction; x horizontal in the face.
- hinge_knob: z = the rotation axis, signed outward (toward the knob's bulk from its
  joint anchor); x along the knob's longest extent in the face plane.
- line_fixed_handle: z = the outward normal of what it is mounted on (the door's or
  drawer's z, or the object's front); x along the bar (its longest extent across z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh

from yoeo_robot.errors import InputError, UsageError
from yoeo_robot.evalsets.assembly import Assembly, Hinge, Slide
from yoeo_robot.evalsets.mujoco_geoms import (
    MissingModelPackage,
    ModelSource,
    PosedGeom,
    body_id,
    body_key,
    joint_info,
    joint_world,
    load_model,
    package_root,
    posed_geoms,
)
from yoeo_robot.parts import JOINT_PRIORS
from yoeo_robot.synth.articulated import ArticulatedObject

__all__ = [
    "MUJOCO_CATEGORIES",
    "MUJOCO_OBJECTS",
    "SOURCES",
    "Match",
    "MissingModelPackage",
    "MujocoObject",
    "PartRule",
    "build_mujoco_object",
    "check_source",
]

UP = np.array([0.0, 0.0, 1.0])
HINGE_TOLERANCE = 0.08
"""How far (fraction of the box diagonal) a model's hinge may lie from the spec's line."""


@dataclass(frozen=True)
class Match:
    """Selects geoms: each non-empty field must contain the geom's value."""

    meshes: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ()
    materials: tuple[str, ...] = ()
    names: tuple[str, ...] = ()
    bodies: tuple[str, ...] = ()

    def __call__(self, g: PosedGeom) -> bool:
        return (
            (not self.meshes or g.mesh_name in self.meshes)
            and (not self.kinds or g.kind in self.kinds)
            and (not self.materials or g.material in self.materials)
            and (not self.names or g.name in self.names)
            and (not self.bodies or g.body in self.bodies)
        )


ANY = Match()


@dataclass(frozen=True)
class PartRule:
    """One labelled part: class ``class_id``, made of the geoms that the joint of body
    ``moved_by`` moves and ``geoms`` selects.

    An articulated class owns that joint (``closed``: which end of the MuJoCo range is the
    closed state, "lower", "upper", or "zero" for a knob). A fixed class (handles) is
    mounted on the part named ``parent``, or on the body when ``parent`` is empty (then
    ``moved_by`` may name a joint that is frozen, or be "" for static geometry);
    ``outward`` is its mounting normal in the model frame when it has no parent.
    ``split``: one part per connected cluster of the selected geoms (two handles alike).
    """

    name: str
    class_id: int
    moved_by: str
    geoms: Match = ANY
    parent: str = ""
    closed: str = "zero"
    outward: tuple[float, float, float] = (0.0, -1.0, 0.0)
    split: bool = False


@dataclass(frozen=True)
class MujocoObject:
    """One model of one package, labelled; see the module docstring.

    ``roots``: the bodies whose subtrees make the object (empty: the whole model), less
    the subtrees of ``exclude``.
    ``static``: geoms that a labelled joint moves but that stay in the body because they
    are solids of revolution about its axis (a dial's base disc). ``front``: the direction
    the object faces in the model frame (turned to -y). ``scale``: range of the uniform
    scale. ``wall``: shown hung on a wall. ``licence``: of the model's files.
    """

    category: str
    source: ModelSource
    parts: tuple[PartRule, ...]
    licence: str
    origin: str
    roots: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    static: Match | None = None
    front: tuple[float, float, float] = (0.0, -1.0, 0.0)
    scale: tuple[float, float] = (0.85, 1.2)
    wall: bool = False
    notes: str = ""

    @property
    def classes(self) -> frozenset[int]:
        return frozenset(r.class_id for r in self.parts)


# ----- the tables --------------------------------------------------------------------
_KIT = "envs/assets/kitchen_franka/kitchen_assets/"
_KIT_LICENCE = "Apache-2.0 (Copyright 2020 Google LLC; adept_envs kitchen, Vikash Kumar)"


def _kitchen(item: str) -> ModelSource:
    return ModelSource(
        "gymnasium_robotics",
        (f"{_KIT}item_assets/{item}_asset.xml",),
        (f"{_KIT}item_assets/{item}_chain.xml",),
        meshdir="envs/assets/kitchen_franka/franka_assets/meshes",
        texturedir=f"{_KIT}textures",
    )


def _metaworld(item: str) -> ModelSource:
    return ModelSource(
        "metaworld",
        (f"assets/objects/assets/{item}_dependencies.xml",),
        (f"assets/objects/assets/{item}.xml",),
        meshdir="assets/objects",
        texturedir="assets/objects",
    )


_MW_LICENCE = "MIT (Copyright 2019 Meta-World Team)"
_RS_LICENCE = (
    "MIT (Copyright 2022 Stanford Vision and Learning Lab and UT Robot Perception and Learning Lab)"
)

MUJOCO_OBJECTS: dict[str, MujocoObject] = {
    o.category: o
    for o in (
        MujocoObject(
            "kitchen_microwave",
            _kitchen("microwave"),
            (
                PartRule(
                    "door",
                    4,
                    "microdoorroot",
                    Match(meshes=("microdoor", "microwindow")),
                    closed="upper",
                ),
                PartRule("handle", 1, "microdoorroot", Match(kinds=("capsule",)), parent="door"),
            ),
            _KIT_LICENCE,
            "gymnasium-robotics kitchen_franka/kitchen_assets/item_assets/microwave_*.xml",
            notes="door hinged on the left with a bar handle; the front buttons are not "
            "articulated in the model (body)",
        ),
        MujocoObject(
            "kitchen_hinge_cabinet",
            _kitchen("hingecabinet"),
            (
                PartRule("left_door", 4, "hingeleftdoor", Match(kinds=("box",)), closed="upper"),
                PartRule(
                    "left_handle",
                    1,
                    "hingeleftdoor",
                    Match(kinds=("cylinder",)),
                    parent="left_door",
                ),
                PartRule("right_door", 4, "hingerightdoor", Match(kinds=("box",)), closed="lower"),
                PartRule(
                    "right_handle",
                    1,
                    "hingerightdoor",
                    Match(kinds=("cylinder",)),
                    parent="right_door",
                ),
            ),
            _KIT_LICENCE,
            "gymnasium-robotics kitchen_franka/kitchen_assets/item_assets/hingecabinet_*.xml",
            wall=True,
            notes="a pair of doors hinged on the outer sides, bar handles near the middle",
        ),
        MujocoObject(
            "kitchen_slide_cabinet",
            _kitchen("slidecabinet"),
            (PartRule("handle", 1, "slidelink", Match(kinds=("cylinder",))),),
            _KIT_LICENCE,
            "gymnasium-robotics kitchen_franka/kitchen_assets/item_assets/slidecabinet_*.xml",
            wall=True,
            notes="the door slides sideways in its own plane: no spec class has that joint, "
            "so it is frozen at a random opening (body) and only its bar handle is labelled",
        ),
        MujocoObject(
            "kitchen_range_hood",
            _kitchen("oven"),
            tuple(PartRule(f"knob_{i}", 8, f"knob {i}", closed="zero") for i in range(1, 5)),
            _KIT_LICENCE,
            "gymnasium-robotics kitchen_franka/kitchen_assets/item_assets/oven_*.xml (hood)",
            roots=("hoodroot", "knob 1", "knob 2", "knob 3", "knob 4"),
            wall=True,
            notes="the four burner knobs on the hood's front; the light switch (a lever "
            "turning about a vertical axis) and the light block fit no spec class and are "
            "frozen at random values",
        ),
        MujocoObject(
            "kitchen_oven",
            _kitchen("oven"),
            (
                PartRule(
                    "handle",
                    1,
                    "",
                    Match(kinds=("cylinder",), materials=("oven_black",)),
                    split=True,
                ),
            ),
            _KIT_LICENCE,
            "gymnasium-robotics kitchen_franka/kitchen_assets/item_assets/oven_*.xml (range)",
            roots=("ovenroot",),
            exclude=("knob 1", "knob 2", "knob 3", "knob 4"),
            scale=(0.7, 0.95),
            notes="the range without its hood: two bar handles on fronts the model does not "
            "articulate; burners frozen",
        ),
        MujocoObject(
            "robosuite_door",
            ModelSource(
                "robosuite",
                ("models/assets/objects/door.xml",),
                texturedir="models/assets/objects",
            ),
            (
                PartRule("door", 4, "door", closed="lower"),
                PartRule("handle", 1, "door", Match(bodies=("latch",)), parent="door"),
            ),
            _RS_LICENCE,
            "robosuite models/assets/objects/door.xml (after mj_envs, Apache-2.0)",
            front=(-1.0, 0.0, 0.0),
            scale=(0.9, 1.4),
            notes="a door in a two-post frame opening 0.4 rad toward its lever handle",
        ),
        MujocoObject(
            "metaworld_drawer",
            _metaworld("drawer"),
            (
                PartRule("drawer", 5, "drawer_link", Match(meshes=("drawer",)), closed="upper"),
                PartRule(
                    "handle", 1, "drawer_link", Match(meshes=("drawerhandle",)), parent="drawer"
                ),
            ),
            _MW_LICENCE,
            "metaworld assets/objects/assets/drawer*.xml",
            scale=(1.2, 2.0),
        ),
        MujocoObject(
            "metaworld_laptop",
            _metaworld("laptop"),
            (PartRule("lid", 7, "laptoplid_link", closed="upper"),),
            _MW_LICENCE,
            "metaworld assets/objects/assets/laptop*.xml",
            scale=(0.8, 1.1),
            notes="closed at the upper end of its range (the model's 0 is the lid upright)",
        ),
        MujocoObject(
            "metaworld_dial",
            _metaworld("dial"),
            (PartRule("dial", 8, "#1", closed="zero"),),
            _MW_LICENCE,
            "metaworld assets/objects/assets/dial*.xml",
            static=Match(meshes=("dial",)),
            scale=(0.8, 1.4),
            notes="the grip and its red mark turn; the base disc (a solid of revolution "
            "about the axis) stays in the body",
        ),
        MujocoObject(
            "metaworld_buttonbox",
            _metaworld("buttonbox"),
            (PartRule("button", 3, "button", closed="upper"),),
            _MW_LICENCE,
            "metaworld assets/objects/assets/buttonbox*.xml",
            scale=(0.8, 1.2),
        ),
        MujocoObject(
            "metaworld_window",
            _metaworld("window"),
            (PartRule("handle", 1, "#2", Match(materials=("window_black",))),),
            _MW_LICENCE,
            "metaworld assets/objects/assets/window*.xml",
            scale=(1.4, 2.2),
            wall=True,
            notes="the sash slides up in its own plane: no spec class has that joint, so it "
            "is frozen at a random opening and only its pull handle is labelled",
        ),
    )
}
"""Every labelled model, by category."""

SOURCES: dict[str, tuple[str, ...]] = {
    "kitchen": tuple(c for c in MUJOCO_OBJECTS if c.startswith("kitchen_")),
    "robosuite": tuple(c for c in MUJOCO_OBJECTS if c.startswith("robosuite_")),
    "metaworld": tuple(c for c in MUJOCO_OBJECTS if c.startswith("metaworld_")),
}
"""Object sources made of MuJoCo models, and the categories each adds."""

MUJOCO_CATEGORIES: tuple[str, ...] = tuple(MUJOCO_OBJECTS)


def check_source(source: str) -> None:
    """Raise :class:`MissingModelPackage` if ``source``'s package is not installed,
    :class:`UsageError` for an unknown source."""
    if source not in SOURCES:
        raise UsageError(
            f"unknown object source {source!r} (valid: procedural, {', '.join(SOURCES)})"
        )
    package_root(MUJOCO_OBJECTS[SOURCES[source][0]].source.module)


# ----- geometry helpers --------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _across(axis: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """``axis`` made orthogonal to ``normal``, if it is within 0.6 deg of being so (the
    models write quarter turns as 1.57 rad) else None."""
    if abs(axis @ normal) > 0.01:
        return None
    return _unit(axis - (axis @ normal) * normal)


def _snap(direction: np.ndarray, normal: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """The axis of ``frame`` (columns, +-) across ``normal`` nearest ``direction``, made
    exactly orthogonal to ``normal``; ``direction`` itself when no axis is across."""
    d = direction - (direction @ normal) * normal
    best, score = None, -np.inf
    for axis in np.hstack([frame, -frame]).T:
        a = _across(axis, normal)
        if a is not None and a @ d > score:
            best, score = a, a @ d
    return best if best is not None else _unit(d)


def _longest_across(vertices: np.ndarray, normal: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """The positive axis of ``frame`` across ``normal`` along which ``vertices`` extend
    furthest (ties: the first), made exactly orthogonal to ``normal``; a PCA direction
    when no axis is across."""
    best, extent = None, -1.0
    for axis in frame.T:
        a = _across(axis, normal)
        if a is not None:
            span = float(np.ptp(vertices @ a))
            if span > extent + 1e-9:
                best, extent = a, span
    if best is not None:
        return best
    flat = vertices - vertices.mean(axis=0)
    flat = flat - np.outer(flat @ normal, normal)
    return _unit(np.linalg.svd(flat, full_matrices=False)[2][0])


def _clusters(geoms: Sequence[PosedGeom], gap: float = 1e-3) -> list[list[PosedGeom]]:
    """Groups of geoms whose bounding boxes touch (within ``gap`` [m])."""
    boxes = [g.mesh.bounds for g in geoms]
    label = list(range(len(geoms)))

    def root(i: int) -> int:
        while label[i] != i:
            i = label[i]
        return i

    for i in range(len(geoms)):
        for j in range(i + 1, len(geoms)):
            a, b = boxes[i], boxes[j]
            if np.all(a[0] <= b[1] + gap) and np.all(b[0] <= a[1] + gap):
                label[root(j)] = root(i)
    groups: dict[int, list[PosedGeom]] = {}
    for i, g in enumerate(geoms):
        groups.setdefault(root(i), []).append(g)
    return list(groups.values())


def _color(geoms: Sequence[PosedGeom]) -> tuple[int, int, int]:
    largest = max(geoms, key=lambda g: float(np.prod(np.ptp(g.mesh.vertices, axis=0) + 1e-3)))
    c = np.clip(np.asarray(largest.rgba[:3]) * 255.0, 0, 255)
    return (int(c[0]), int(c[1]), int(c[2]))


def _geom_names(geoms: Sequence[PosedGeom]) -> str:
    return "+".join(sorted({g.mesh_name or g.name or g.kind for g in geoms}))


def _in_roots(model, bid: int, roots: set[int]) -> bool:
    while bid > 0:
        if bid in roots:
            return True
        bid = int(model.body_parentid[bid])
    return False


# ----- building ----------------------------------------------------------------------
@dataclass
class _Joint:
    rule: PartRule
    sign: float  # ours = sign * (mujoco - closed)
    closed: float
    limits: tuple[float, float]
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _closed_value(rule: PartRule, lo: float, hi: float) -> tuple[float, float]:
    """(closed MuJoCo value, sign) of an articulated rule."""
    if rule.closed == "lower":
        return lo, 1.0
    if rule.closed == "upper":
        return hi, -1.0
    if not lo <= 0.0 <= hi:
        raise ValueError(f"part {rule.name}: range [{lo}, {hi}] does not contain 0")
    return 0.0, 1.0


def build_mujoco_object(category: str, rng: np.random.Generator) -> ArticulatedObject:
    """One object of MuJoCo-model category ``category`` (every labelled joint closed;
    deterministic for a given generator state).

    Raises :class:`InputError` for an unknown category, :class:`MissingModelPackage`
    when its package is not installed."""
    if category not in MUJOCO_OBJECTS:
        raise InputError(
            f"unknown MuJoCo-model category {category!r} (valid: {', '.join(MUJOCO_CATEGORIES)})",
            key="category",
        )
    spec = MUJOCO_OBJECTS[category]
    model = load_model(spec.source)
    roots = {body_id(model, r) for r in spec.roots}
    excluded = {body_id(model, r) for r in spec.exclude}
    if -1 in roots | excluded:
        raise ValueError(f"{category}: a body of {spec.roots + spec.exclude} is not in the model")

    def kept(bid: int) -> bool:
        return (not roots or _in_roots(model, bid, roots)) and not _in_roots(model, bid, excluded)

    # labelled joints closed, every other joint of the object frozen at a random value
    owners = {r.moved_by: r for r in spec.parts if r.class_id not in (1, 2)}
    qpos: dict[str, float] = {}
    joints: dict[str, _Joint] = {}
    baked: dict[str, float] = {}
    for j in range(model.njnt):
        bid = int(model.jnt_bodyid[j])
        if not kept(bid):
            continue
        key = body_key(model, bid)
        info = joint_info(model, key)
        if key in owners:
            closed, sign = _closed_value(owners[key], info.lower, info.upper)
            span = (sign * (info.lower - closed) + 0.0, sign * (info.upper - closed) + 0.0)
            joints[key] = _Joint(owners[key], sign, closed, (min(span), max(span)))
            qpos[key] = closed
        else:
            baked[key] = float(rng.uniform(info.lower, info.upper))
            qpos[key] = baked[key]
    scale = float(rng.uniform(*spec.scale))

    # the model frame turned so that the front faces -y, then scaled
    f = _unit(np.asarray(spec.front, dtype=float))
    yaw = np.arctan2(-1.0, 0.0) - np.arctan2(f[1], f[0])
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    turn[np.abs(turn) < 1e-12] = 0.0

    def place(points: np.ndarray) -> np.ndarray:
        return scale * (np.asarray(points, dtype=float) @ turn.T)

    geoms = []
    for g in posed_geoms(model, qpos):
        if not kept(body_id(model, g.body)):
            continue
        mesh = trimesh.Trimesh(place(g.mesh.vertices), g.mesh.faces, process=False)
        geoms.append(PosedGeom(**{**g.__dict__, "mesh": mesh}))
    for key, joint in joints.items():
        point, axis = joint_world(model, key, qpos)
        joint.point, joint.axis = place(point), _unit(turn @ axis)

    # geoms -> parts: handles take theirs first, the owner of a joint the rest
    taken: set[int] = set()
    chosen: dict[str, list[PosedGeom]] = {}
    order = [r for r in spec.parts if r.class_id in (1, 2)] + [
        r for r in spec.parts if r.class_id not in (1, 2)
    ]
    for rule in order:
        picked = [
            g
            for g in geoms
            if g.index not in taken
            and g.moved_by == rule.moved_by
            and rule.geoms(g)
            and not (spec.static is not None and spec.static(g))
        ]
        if not picked:
            raise ValueError(f"{category} part {rule.name}: no geom matches {rule.geoms}")
        taken |= {g.index for g in picked}
        chosen[rule.name] = picked
    loose = [
        g.index
        for g in geoms
        if g.index not in taken
        and g.moved_by in joints
        and not (spec.static is not None and spec.static(g))
    ]
    if loose:
        raise ValueError(f"{category}: geoms {loose} move with a labelled joint but are in no part")

    body = [g for g in geoms if g.index not in taken]
    a = Assembly(category, body_color=_color(body), hinge_tolerance=HINGE_TOLERANCE)
    a.add_body(*(g.mesh for g in body))
    frame = turn  # the model's axes in the object frame
    index: dict[str, int] = {}
    z_of: dict[str, np.ndarray] = {}
    hinge_offsets: dict[str, float] = {}
    for rule in spec.parts:  # parents are listed before their children
        groups = _clusters(chosen[rule.name]) if rule.split else [chosen[rule.name]]
        for n, group in enumerate(groups):
            name = rule.name if len(groups) == 1 else f"{rule.name}_{n + 1}"
            verts = np.vstack([g.mesh.vertices for g in group])
            meshes = [g.mesh for g in group]
            color = _color(group)
            joint = joints.get(rule.moved_by) if rule.class_id not in (1, 2) else None
            if rule.class_id in (4, 7):
                x = joint.sign * joint.axis
                y = _snap(verts.mean(axis=0) - joint.point, x, frame)
                z = np.cross(x, y)
                mech = Hinge(tuple(joint.point), tuple(x))
            elif rule.class_id == 8:
                lever = (verts - joint.point) @ joint.axis
                z = joint.axis if float(lever.mean()) >= 0 else -joint.axis
                joint.sign = float(np.sign(z @ joint.axis))  # closed at 0: only the sense
                lo, hi = (joint.sign * v for v in joint.limits)
                joint.limits = (min(lo, hi), max(lo, hi))
                x = _longest_across(verts, z, frame)
                mech = Hinge(tuple(joint.point), tuple(z))
            elif rule.class_id == 5:
                z = joint.sign * joint.axis
                x = _unit(np.cross(UP, z)) if abs(z @ UP) < 0.99 else frame[:, 0].copy()
                mech = Slide(tuple(z))
            elif rule.class_id == 3:
                press = joint.sign * joint.axis
                z = -press
                x = _unit(np.cross(UP, z)) if abs(z @ UP) < 0.99 else frame[:, 0].copy()
                mech = Slide(tuple(press))
            elif rule.class_id in (1, 2):
                z = z_of[rule.parent] if rule.parent else _unit(turn @ np.asarray(rule.outward))
                x = _longest_across(verts, z, frame)
                mech = None
            else:
                raise ValueError(f"{category} part {rule.name}: class {rule.class_id} unsupported")
            limits = (0.0, 0.0) if mech is None else joint.limits
            if isinstance(mech, Slide):
                limits = (scale * limits[0], scale * limits[1])
            k = a.add_part(
                rule.class_id,
                name,
                meshes,
                x,
                z,
                joint=mech,
                limits=limits,
                parent=index[rule.parent] if rule.parent else -1,
                color=color,
                style=f"{spec.source.module}:{_geom_names(group)}",
            )
            index[name] = k
            z_of[name] = z
            if isinstance(mech, Hinge):
                hinge_offsets[name] = _hinge_offset(
                    a, k, rule.class_id, np.asarray(mech.point), np.asarray(mech.direction)
                )
    a.params.update(
        {
            "source": spec.source.module,
            "model": spec.origin,
            "licence": spec.licence,
            "scale": scale,
            "frozen_joints": baked,
            "hinge_offset_m": hinge_offsets,
        }
    )
    obj = a.build()
    extra = obj.classes - spec.classes
    if extra:
        raise RuntimeError(f"the {category} table made undeclared classes {sorted(extra)}")
    return obj


def _hinge_offset(
    a: Assembly, k: int, class_id: int, point: np.ndarray, direction: np.ndarray
) -> float:
    """Distance [m] from the model's hinge line to the spec's line of part ``k``."""
    T = a.rest_pose(k)
    prior = np.asarray(JOINT_PRIORS[class_id].origin_extent) * a.extents(k)
    spec_point = T[:3, :3] @ prior + T[:3, 3]
    d = point - spec_point
    d = d - (d @ direction) * direction
    return float(np.linalg.norm(d))
