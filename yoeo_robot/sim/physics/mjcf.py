"""MJCF of the physical world: the arm from the planner's URDF, the hand, an object, the table.

The arm is read from the same generated URDF that the planner's Pinocchio model loads
(:func:`yoeo_robot.planning.urdf_gen.urdf_dir`): every URDF joint origin becomes a body
frame, every revolute/continuous joint a hinge with the URDF's axis and limits, every
collision cylinder a cylinder geom, and the fixed ``tool`` frame a body (with a ``tool``
site) that carries the fingers. Joint positions are therefore Kinova API angles [rad], as
everywhere in the project, and the ``tool`` site is the planner's tool frame. The URDF's
``fingers`` proxy cylinder is replaced by the three finger bodies of
:class:`~yoeo_robot.sim.physics.config.HandPhysics`.

An articulated object (:class:`~yoeo_robot.synth.articulated.ArticulatedObject`, placed
by :class:`~yoeo_robot.sim.world.PlacedObject`) becomes one static body for its frame and
one body per part, nested as the parts are (a handle inside its drawer). A part's body frame
is its rest frame in its parent's frame (``parent_T_rest``), and its joint is the part's
own joint (hinge or slide, the same origin, axis and limits), so MuJoCo's joint coordinate
*is* the object's joint value. Collision geometry comes from the part's mesh split into its
connected pieces (the procedural objects are unions of boxes, cylinders and tubes): an
axis-aligned box piece becomes a box geom, any other convex piece a convex mesh, and a
concave piece (a bow handle, a bucket handle) is split into slabs whose hulls stay close to
its volume (or by ``coacd`` when that package is installed), so a drawer's tray stays
hollow. Masses come from the pieces' volumes and the materials' densities.

Contacts: the arm and fingers collide with the object and the table; the object's own parts
do not collide with each other or with its body (the joints and their limits carry that
load, and the procedural parts may touch at rest); the arm does not collide with itself
(the planner keeps it clear).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from yoeo_robot.parts import JointType
from yoeo_robot.sim.lab import perturbed_origin, urdf_origin
from yoeo_robot.sim.physics.config import LINK_MASSES_KG, PhysicsConfig

__all__ = [
    "FINGER_JOINTS",
    "TOOL_SITE",
    "ConvexPiece",
    "MJCFModel",
    "ModelLayout",
    "build_mjcf",
    "convex_pieces",
]

TOOL_SITE = "tool"
FINGER_JOINTS = ("finger_joint_1", "finger_joint_2", "finger_joint_3")

# contype/conaffinity bits: the robot (1) touches the scene (2), nothing else touches
_ROBOT_BITS = {"contype": "1", "conaffinity": "0"}
_SCENE_BITS = {"contype": "2", "conaffinity": "1"}
_FIXTURE_CLASSES = {1, 2, 3, 8, 9}


@dataclass(frozen=True)
class ModelLayout:
    """Names in the generated model, so the world can find its joints and actuators.

    Attributes:
        robot: the arm's type code.
        arm_joints: ``joint_1`` .. ``joint_6``.
        finger_joints: the finger hinges.
        object_joints: per object part, its joint's name (None for a fixed part).
        object_parts: per object part, its body's name.
        locked_parts: indices of parts whose joint range was made zero.
        object_initial: per part, the joint value the world starts at [m or rad].
    """

    robot: str
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    object_joints: tuple[str | None, ...] = ()
    object_parts: tuple[str, ...] = ()
    locked_parts: tuple[int, ...] = ()
    object_initial: tuple[float, ...] = ()


@dataclass(frozen=True)
class MJCFModel:
    """The MJCF text and the layout of the names in it."""

    xml: str
    layout: ModelLayout


@dataclass(frozen=True)
class ConvexPiece:
    """One convex collision piece in its part's frame.

    ``kind`` is ``"box"`` (``centre`` (3,), ``half_extents`` (3,), axis-aligned) or
    ``"mesh"`` (``vertices`` (N,3), MuJoCo takes their convex hull); ``volume_m3`` is the
    piece's convex volume [m^3].
    """

    kind: str
    volume_m3: float
    centre: np.ndarray | None = None
    half_extents: np.ndarray | None = None
    vertices: np.ndarray | None = None


# ---------------------------------------------------------------------------- helpers


def _f(values: float | Sequence[float] | np.ndarray) -> str:
    array = np.atleast_1d(np.asarray(values, dtype=float))
    return " ".join(repr(0.0 if abs(v) < 1e-15 else float(v)) for v in array)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()  # x, y, z, w
    return np.array([q[3], q[0], q[1], q[2]])


def _frame_attrs(T: np.ndarray) -> dict[str, str]:
    return {"pos": _f(T[:3, 3]), "quat": _f(_quat_wxyz(T[:3, :3]))}


# ---------------------------------------------------------------------------- the arm


def _link_cylinders(link: ET.Element) -> list[tuple[np.ndarray, float, float]]:
    """(link_T_cylinder, radius, length) of each collision cylinder of a URDF link."""
    out = []
    for collision in link.findall("collision"):
        cylinder = collision.find("geometry/cylinder")
        if cylinder is None:
            continue
        out.append(
            (
                urdf_origin(collision.find("origin")),
                float(cylinder.get("radius")),
                float(cylinder.get("length")),
            )
        )
    return out


def _add_arm(
    worldbody: ET.Element, actuators: ET.Element, robot: str, config: PhysicsConfig, lab=None
):
    from yoeo_robot.planning.urdf_gen import (
        ARM_SPECS,
        FINGERS_LINK,
        JOINT_NAMES,
        LINK_NAMES,
        TOOL_LINK,
        urdf_dir,
    )

    arm = config.arm
    root = ET.fromstring((urdf_dir() / f"{robot}.urdf").read_text(encoding="utf-8"))
    links = {link.get("name"): link for link in root.findall("link")}
    children: dict[str, list[ET.Element]] = {}
    for joint in root.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)
    masses = dict(zip(LINK_NAMES[1:], LINK_MASSES_KG[robot], strict=True))
    gravcomp = "1" if arm.gravity_compensation else "0"

    def add_geoms(body: ET.Element, link_name: str) -> None:
        cylinders = _link_cylinders(links[link_name])
        volumes = [math.pi * r * r * length for _, r, length in cylinders]
        mass = masses.get(link_name)
        for n, ((T, radius, length), volume) in enumerate(zip(cylinders, volumes, strict=True)):
            attrs = {
                "name": f"{link_name}_geom{n}",
                "type": "cylinder",
                "size": _f([radius, length / 2.0]),
                **_frame_attrs(T),
                **_ROBOT_BITS,
            }
            if mass is not None:
                # the link's mass shared over its cylinders by volume
                attrs["mass"] = repr(mass * volume / sum(volumes))
            ET.SubElement(body, "geom", attrs)

    def add_children(body: ET.Element, link_name: str) -> None:
        for joint in children.get(link_name, []):
            child = joint.find("child").get("link")
            kind = joint.get("type")
            T = urdf_origin(joint.find("origin"))
            if child == FINGERS_LINK:
                continue  # the fingers' proxy cylinder: real fingers are added instead
            if child == TOOL_LINK:
                if lab is not None:
                    T = perturbed_origin(T, 6, None, lab)
                tool = ET.SubElement(
                    body, "body", {"name": TOOL_LINK, **_frame_attrs(T), "gravcomp": gravcomp}
                )
                ET.SubElement(tool, "site", {"name": TOOL_SITE, "size": "0.005"})
                _add_fingers(tool, actuators, config, ARM_SPECS[robot].fingers)
                continue
            if kind not in ("revolute", "continuous"):
                raise ValueError(f"unexpected {kind} joint {joint.get('name')} in {robot}.urdf")
            name = joint.get("name")
            i = JOINT_NAMES.index(name)
            axis = [float(v) for v in joint.find("axis").get("xyz").split()]
            if lab is not None:
                T = perturbed_origin(T, i, np.array(axis), lab)
            child_body = ET.SubElement(
                body, "body", {"name": child, **_frame_attrs(T), "gravcomp": gravcomp}
            )
            limit = joint.find("limit")
            tau = arm.torque_limit_nm[i]
            attrs = {
                "name": name,
                "type": "hinge",
                "axis": _f(axis),
                "armature": repr(arm.armature[i]),
                "damping": repr(arm.damping[i]),
                "frictionloss": repr(arm.frictionloss[i]),
                "actuatorfrcrange": _f([-tau, tau]),
                "actuatorgravcomp": "true" if arm.gravity_compensation else "false",
            }
            ctrl_limit = float(limit.get("velocity"))
            servo = {
                "name": f"{name}_lag",
                "joint": name,
                "kp": repr(arm.servo_kp[i]),
                "forcerange": _f([-tau, tau]),
                "ctrlrange": _f([-ctrl_limit, ctrl_limit]),
            }
            if kind == "revolute":
                lower, upper = float(limit.get("lower")), float(limit.get("upper"))
                attrs["range"] = _f([lower, upper])
                # the integrated set-point never runs past the joint's own stops
                servo["actrange"] = _f([lower, upper])
            ET.SubElement(child_body, "joint", attrs)
            add_geoms(child_body, child)
            ET.SubElement(actuators, "intvelocity", servo)
            ET.SubElement(
                actuators,
                "velocity",
                {
                    "name": f"{name}_rate",
                    "joint": name,
                    "kv": repr(arm.servo_kv[i]),
                    "forcerange": _f([-tau, tau]),
                    "ctrlrange": _f([-ctrl_limit, ctrl_limit]),
                },
            )
            add_children(child_body, child)

    base = ET.SubElement(worldbody, "body", {"name": LINK_NAMES[0]})
    add_geoms(base, LINK_NAMES[0])
    add_children(base, LINK_NAMES[0])


def _finger_direction(side: float, angle_rad: float) -> np.ndarray:
    """A unit vector in the tool's x-z plane tilted ``angle_rad`` outward (toward
    ``side`` * x) from the approach axis z."""
    return np.array([side * math.sin(angle_rad), 0.0, math.cos(angle_rad)])


def _add_fingers(
    tool: ET.Element, actuators: ET.Element, config: PhysicsConfig, fingers: int
) -> None:
    hand = config.hand
    gravcomp = "1" if config.arm.gravity_compensation else "0"
    knuckles = hand.knuckles_m if fingers == 3 else hand.two_finger_knuckles_m
    torque = hand.finger_torque_nm(len(knuckles))
    for n, knuckle in enumerate(knuckles, start=1):
        side = 1.0 if knuckle[0] > 0 else -1.0
        body = ET.SubElement(
            tool, "body", {"name": f"finger_{n}", "pos": _f(knuckle), "gravcomp": gravcomp}
        )
        joint = FINGER_JOINTS[n - 1]
        # closing turns the finger toward the palm's axis: about -y for +x fingers
        ET.SubElement(
            body,
            "joint",
            {
                "name": joint,
                "type": "hinge",
                "axis": _f([0.0, -side, 0.0]),
                "range": _f([0.0, hand.travel_rad]),
                "damping": repr(hand.finger_damping),
                "armature": repr(hand.finger_armature),
            },
        )
        proximal_end = hand.proximal_length_m * _finger_direction(side, hand.open_angle_rad)
        tip = proximal_end + hand.distal_length_m * _finger_direction(
            side, hand.open_angle_rad - hand.distal_bend_rad
        )
        common = {
            "type": "capsule",
            "size": repr(hand.finger_radius_m),
            "condim": "4",
            "friction": _f(hand.friction),
            "mass": repr(hand.mass_kg / 2.0),
            **_ROBOT_BITS,
        }
        ET.SubElement(
            body,
            "geom",
            {"name": f"finger_{n}_proximal", "fromto": _f([*np.zeros(3), *proximal_end]), **common},
        )
        ET.SubElement(
            body,
            "geom",
            {"name": f"finger_{n}_distal", "fromto": _f([*proximal_end, *tip]), **common},
        )
        ET.SubElement(
            actuators,
            "position",
            {
                "name": f"finger_{n}",
                "joint": joint,
                "kp": repr(hand.finger_kp),
                "ctrlrange": _f([0.0, hand.travel_rad]),
                "forcerange": _f([-torque, torque]),
            },
        )


# ---------------------------------------------------------------------------- objects


def _hull_volume(vertices: np.ndarray) -> float:
    from scipy.spatial import ConvexHull, QhullError

    if len(vertices) < 4:
        return 0.0
    try:
        return float(ConvexHull(vertices).volume)
    except QhullError:
        return 0.0  # flat or degenerate


def _piece(vertices: np.ndarray) -> ConvexPiece | None:
    vertices = np.asarray(vertices, dtype=float)
    volume = _hull_volume(vertices)
    if volume <= 1e-12:
        return None
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    box_volume = float(np.prod(hi - lo))
    if abs(box_volume - volume) <= 1e-6 * box_volume:
        return ConvexPiece("box", volume, centre=(lo + hi) / 2.0, half_extents=(hi - lo) / 2.0)
    return ConvexPiece("mesh", volume, vertices=vertices)


def _slab_vertices(mesh, normal: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Vertices of the part of ``mesh`` between the planes ``normal . x = lo`` and ``= hi``
    (the cut's boundary included, so their hull is the slab of the solid)."""
    from trimesh.intersections import slice_mesh_plane

    piece = slice_mesh_plane(mesh, normal, normal * lo, cap=False)
    if piece is None or len(piece.faces) == 0:
        return np.empty((0, 3))
    piece = slice_mesh_plane(piece, -normal, normal * hi, cap=False)
    if piece is None or len(piece.faces) == 0:
        return np.empty((0, 3))
    return np.asarray(piece.vertices)


def _split_concave(mesh, volume: float, tolerance: float, max_slabs: int) -> list[ConvexPiece]:
    """A concave piece split into slabs along one of its principal axes: the axis and count
    whose slab hulls add up to the least volume (stopping at ``tolerance`` over the piece's
    own volume)."""
    try:  # an optional, better decomposition
        import coacd

        parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=0.02)
        pieces = [_piece(np.asarray(v)) for v, _ in parts]
        return [p for p in pieces if p is not None]
    except ImportError:
        pass
    vertices = np.asarray(mesh.vertices)
    centred = vertices - vertices.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    best: tuple[float, list[ConvexPiece]] | None = None
    for normal in axes:
        s = vertices @ normal
        s_lo, s_hi = float(s.min()), float(s.max())
        for count in range(2, max_slabs + 1):
            cuts = np.linspace(s_lo, s_hi, count + 1)
            pieces = [
                _piece(_slab_vertices(mesh, normal, cuts[k], cuts[k + 1])) for k in range(count)
            ]
            pieces = [p for p in pieces if p is not None]
            total = sum(p.volume_m3 for p in pieces)
            if best is None or total < best[0]:
                best = (total, pieces)
            if total <= volume * (1.0 + tolerance):
                return pieces
    assert best is not None
    return best[1]


def convex_pieces(mesh, tolerance: float = 0.03, max_slabs: int = 12) -> list[ConvexPiece]:
    """Convex collision pieces of ``mesh`` (a trimesh, any frame; pieces in that frame).

    Each connected component that is convex (its hull within ``tolerance`` of its volume)
    is one piece; a concave one is split (see :func:`_split_concave`). A component that is
    not a closed surface has no volume to compare with and is taken as its hull.
    """
    pieces: list[ConvexPiece] = []
    for component in mesh.split(only_watertight=False):
        vertices = np.asarray(component.vertices)
        hull_volume = _hull_volume(vertices)
        if hull_volume <= 1e-12:
            continue
        volume = abs(float(component.volume)) if component.is_watertight else hull_volume
        if hull_volume <= volume * (1.0 + tolerance):
            piece = _piece(vertices)
            if piece is not None:
                pieces.append(piece)
        else:
            pieces.extend(_split_concave(component, volume, tolerance, max_slabs))
    return pieces


def _add_pieces(
    body: ET.Element,
    asset: ET.Element,
    pieces: Sequence[ConvexPiece],
    prefix: str,
    density: float,
    friction: Sequence[float],
) -> None:
    for n, piece in enumerate(pieces):
        attrs = {
            "name": f"{prefix}_geom{n}",
            "density": repr(density),
            "friction": _f(friction),
            **_SCENE_BITS,
        }
        if piece.kind == "box":
            attrs.update(type="box", pos=_f(piece.centre), size=_f(piece.half_extents))
        else:
            mesh_name = f"{prefix}_mesh{n}"
            ET.SubElement(
                asset, "mesh", {"name": mesh_name, "vertex": _f(piece.vertices.reshape(-1))}
            )
            attrs.update(type="mesh", mesh=mesh_name)
        ET.SubElement(body, "geom", attrs)


def _add_object(
    worldbody: ET.Element,
    asset: ET.Element,
    placed,
    config: PhysicsConfig,
    locked: set[int],
) -> tuple[list[str | None], list[str], list[float]]:
    physics = config.objects
    obj = placed.obj
    root = ET.SubElement(
        worldbody, "body", {"name": "object", **_frame_attrs(placed.base_T_object)}
    )
    _add_pieces(
        root,
        asset,
        convex_pieces(obj.body, physics.convex_tolerance),
        "object_body",
        physics.density_kg_m3,
        physics.friction,
    )
    bodies: list[ET.Element] = []
    joint_names: list[str | None] = []
    part_names: list[str] = []
    initial: list[float] = []
    states = obj.joint_states
    for k, part in enumerate(obj.parts):
        parent = root if part.parent < 0 else bodies[part.parent]
        name = f"part_{k}"
        body = ET.SubElement(parent, "body", {"name": name, **_frame_attrs(part.parent_T_rest)})
        bodies.append(body)
        part_names.append(name)
        joint = part.joint
        if joint.joint_type == JointType.fixed:
            joint_names.append(None)
            initial.append(0.0)
        else:
            revolute = joint.joint_type == JointType.revolute
            lower, upper = float(joint.lower), float(joint.upper)
            value = float(states[k])
            if k in locked:
                lower, upper, value = 0.0, physics.locked_range, 0.0
            if upper <= lower:  # a part with no travel: as good as locked
                upper = lower + physics.locked_range
            ET.SubElement(
                body,
                "joint",
                {
                    "name": f"part_{k}_joint",
                    "type": "hinge" if revolute else "slide",
                    "pos": _f(joint.origin),
                    "axis": _f(joint.axis),
                    "range": _f([lower, upper]),
                    "damping": repr(
                        physics.revolute_damping if revolute else physics.prismatic_damping
                    ),
                    "frictionloss": repr(
                        physics.revolute_frictionloss
                        if revolute
                        else physics.prismatic_frictionloss
                    ),
                    "armature": repr(physics.armature),
                },
            )
            joint_names.append(f"part_{k}_joint")
            initial.append(value)
        density = (
            physics.fixture_density_kg_m3
            if int(part.class_id) in _FIXTURE_CLASSES
            else physics.density_kg_m3
        )
        _add_pieces(
            body,
            asset,
            convex_pieces(part.mesh, physics.convex_tolerance),
            name,
            density,
            physics.friction,
        )
    return joint_names, part_names, initial


def _add_table(worldbody: ET.Element, table, friction: Sequence[float]) -> None:
    lo = np.array([table.x_range_m[0], table.y_range_m[0], table.top_z_m - table.thickness_m])
    hi = np.array([table.x_range_m[1], table.y_range_m[1], table.top_z_m])
    ET.SubElement(
        worldbody,
        "geom",
        {
            "name": "table",
            "type": "box",
            "pos": _f((lo + hi) / 2.0),
            "size": _f((hi - lo) / 2.0),
            "friction": _f(friction),
            **_SCENE_BITS,
        },
    )


# ---------------------------------------------------------------------------- model


def build_mjcf(
    robot: str = "j2n6s300",
    placed=None,
    table=None,
    config: PhysicsConfig | None = None,
    *,
    locked_parts: Sequence[int] = (),
    lab=None,
) -> MJCFModel:
    """The MJCF of the arm (``robot``), an optional placed object and an optional table.

    ``placed`` is a :class:`~yoeo_robot.sim.world.PlacedObject` (its current joint values
    become the initial state), ``table`` a :class:`~yoeo_robot.sim.world.TableSpec`;
    ``locked_parts`` are part indices whose joints get a zero range (a stuck drawer).
    ``lab`` (:class:`~yoeo_robot.sim.lab.LabErrors`, None: exact) builds a lab's arm and
    objects: each link body is turned about its joint axis by the joint's encoder offset
    (the joint reports ``q``, the link turns by ``q + offset``; the joint limits stay on the
    reported angle), each joint origin and the tool frame are longer by the link-length
    deltas, and the objects' (and the table's) materials and joint friction take the lab's
    factors (:meth:`~yoeo_robot.sim.lab.LabErrors.object_physics`).
    """
    from yoeo_robot.planning.urdf_gen import ARM_SPECS, JOINT_NAMES

    if robot not in ARM_SPECS:
        raise ValueError(f"unknown robot {robot!r} (known: {', '.join(ARM_SPECS)})")
    config = config or PhysicsConfig()
    if lab is not None:
        config = replace(config, objects=lab.object_physics(config.objects))
    solver = config.solver
    locked = {int(k) for k in locked_parts}
    if placed is not None:
        bad = sorted(k for k in locked if not 0 <= k < len(placed.obj.parts))
        if bad:
            raise ValueError(f"locked parts {bad} out of range [0, {len(placed.obj.parts) - 1}]")
    elif locked:
        raise ValueError("locked_parts given without an object")
    mujoco = ET.Element("mujoco", {"model": f"yoeo_{robot}"})
    ET.SubElement(mujoco, "compiler", {"angle": "radian", "autolimits": "true"})
    ET.SubElement(
        mujoco,
        "option",
        {
            "timestep": repr(solver.timestep_s),
            "integrator": solver.integrator,
            "cone": solver.cone,
            "impratio": repr(solver.impratio),
            "iterations": str(solver.iterations),
            "tolerance": repr(solver.tolerance),
        },
    )
    asset = ET.SubElement(mujoco, "asset")
    worldbody = ET.SubElement(mujoco, "worldbody")
    actuators = ET.SubElement(mujoco, "actuator")
    _add_arm(worldbody, actuators, robot, config, lab)
    object_joints: list[str | None] = []
    object_parts: list[str] = []
    initial: list[float] = []
    if placed is not None:
        object_joints, object_parts, initial = _add_object(worldbody, asset, placed, config, locked)
    if table is not None:
        _add_table(worldbody, table, config.objects.friction)
    ET.indent(mujoco)
    layout = ModelLayout(
        robot=robot,
        arm_joints=tuple(JOINT_NAMES),
        finger_joints=FINGER_JOINTS[: ARM_SPECS[robot].fingers],
        object_joints=tuple(object_joints),
        object_parts=tuple(object_parts),
        locked_parts=tuple(sorted(locked)),
        object_initial=tuple(initial),
    )
    return MJCFModel(ET.tostring(mujoco, encoding="unicode"), layout)
