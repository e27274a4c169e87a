"""What the tripod camera sees of the physical scene: the object at its physical state, the arm.

:func:`render_physical_view` is :func:`~yoeo_robot.sim.world.render_object_view` of the
object at the joint values the MuJoCo world has now (:func:`placed_at_state`), with the
arm's and fingers' collision geoms at their current poses (:func:`arm_meshes`) added as
extra meshes. The arm therefore hides what it stands in front of, and its pixels are
background for the labels (class 0, no part, not the object), as a table or a distractor
is. Depth noise, the lab's camera errors and the cloud's sampling are all
``render_object_view``'s own: nothing is re-implemented here.

Frames: the physics world's frame is the robot base frame, as is the sim world's, so the
geoms' poses (``geom_xpos``, ``geom_xmat``) go into the renderer unchanged.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.errors import InputError

if TYPE_CHECKING:
    import trimesh

    from yoeo_robot.camera import CameraIntrinsics
    from yoeo_robot.scene import Scene
    from yoeo_robot.sim.physics.world import PhysicsWorld
    from yoeo_robot.sim.world import PlacedObject, SimWorld
    from yoeo_robot.synth.render import RGBDFrame

__all__ = [
    "arm_geom_ids",
    "arm_meshes",
    "arm_pixel_mask",
    "at_state",
    "placed_at_state",
    "render_physical_view",
]

_SECTIONS = 24
"""Facets around a cylinder or capsule: 24 keeps the 4.5 cm links within 0.4 mm of round."""

_ICO_SUBDIVISIONS = 2
"""Sphere and ellipsoid tessellation (320 faces: within 1.2 % of the radius)."""

_MASK_TOLERANCE_M = 1e-4
"""An arm hit counts as the pixel's surface when it lies this close to the rendered depth:
the same triangles cast twice in float32 agree to far less than 0.1 mm."""


def arm_geom_ids(physics: PhysicsWorld) -> np.ndarray:
    """Ids of every collision geom of the arm and its fingers (the bodies under the arm's
    base link)."""
    import mujoco

    from yoeo_robot.planning.urdf_gen import LINK_NAMES

    m = physics.model
    base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, LINK_NAMES[0])
    if base < 0:
        raise InputError(f"the physics model has no body {LINK_NAMES[0]!r}", key="physics")
    on_arm = m.body_rootid[m.geom_bodyid] == base
    collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
    return np.flatnonzero(on_arm & collides)


def _local_mesh(model, g: int) -> trimesh.Trimesh | None:
    """Geom ``g``'s surface in its own frame (None for planes and height fields)."""
    import mujoco
    import trimesh

    kind = int(model.geom_type[g])
    size = np.asarray(model.geom_size[g], dtype=float)
    types = mujoco.mjtGeom
    if kind == types.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=_ICO_SUBDIVISIONS, radius=size[0])
    if kind == types.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=_ICO_SUBDIVISIONS, radius=1.0)
        mesh.vertices = mesh.vertices * size
        return mesh
    if kind == types.mjGEOM_CAPSULE:  # size: radius, half-length of the cylinder part (z)
        return trimesh.creation.capsule(
            height=2.0 * size[1], radius=size[0], count=[_SECTIONS, _SECTIONS // 2]
        )
    if kind == types.mjGEOM_CYLINDER:  # size: radius, half-length (z)
        return trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=_SECTIONS)
    if kind == types.mjGEOM_BOX:  # size: half extents
        return trimesh.creation.box(extents=2.0 * size)
    if kind == types.mjGEOM_MESH:  # MuJoCo stores the vertices in the geom's frame
        mesh_id = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
        f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
        return trimesh.Trimesh(
            np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=float),
            np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.int64),
            process=False,
        )
    return None


def arm_meshes(physics: PhysicsWorld) -> list[trimesh.Trimesh]:
    """The arm's and fingers' collision geoms (capsules, cylinders, boxes, spheres,
    ellipsoids, meshes) as meshes in the base frame [m] at the world's current state
    (the poses of the last ``mj_forward`` or step)."""
    import trimesh

    m, d = physics.model, physics.data
    out = []
    for g in arm_geom_ids(physics):
        mesh = _local_mesh(m, int(g))
        if mesh is None:
            continue
        R = d.geom_xmat[g].reshape(3, 3)
        vertices = np.asarray(mesh.vertices) @ R.T + d.geom_xpos[g]
        out.append(trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False))
    return out


def placed_at_state(placed: PlacedObject, physics: PhysicsWorld) -> PlacedObject:
    """A copy of ``placed`` whose object stands at the physics world's part joint values
    [m or rad] (``placed`` itself is not changed). A value a hair past a stop (MuJoCo's
    limits are soft) is clipped to the stop."""
    from yoeo_robot.sim.world import PlacedObject

    values = physics.object_joints()
    if len(values) != len(placed.obj.parts):
        raise InputError(
            f"the physics world has {len(values)} object parts, the placed "
            f"{placed.category} {len(placed.obj.parts)}",
            key="placed",
        )
    obj = placed.obj.copy()
    for k, value in enumerate(values):
        obj.set_joint_state(k, float(value), clip=True)
    return PlacedObject(obj, placed.base_T_object.copy(), placed.facing_base, placed.target_part)


def render_physical_view(
    sim_world: SimWorld,
    physics: PhysicsWorld,
    placed: PlacedObject,
    rng: np.random.Generator,
    n_points: int | None = None,
    **kw: Any,
) -> tuple[Scene, RGBDFrame]:
    """What the tripod camera sees of the physical scene now: the labelled cloud (camera
    frame) and the frame, as :func:`~yoeo_robot.sim.world.render_object_view` makes them,
    of the object at its physical state with the arm drawn in (background for the labels).

    ``n_points`` None keeps every depth pixel (as a sim capture does); the other keywords
    (``noise``, ``crop_margin_m``, ``sampling``, ``distractors``, ``threads``) are
    ``render_object_view``'s; extra ``distractors`` are drawn besides the arm. The scene's
    meta gains ``arm_q_rad`` and ``physics_time_s``.
    """
    from yoeo_robot.sim.world import render_object_view

    extra: Sequence = kw.pop("distractors", ())
    if n_points is None:
        n_points = sim_world.depth_intrinsics.width * sim_world.depth_intrinsics.height
    scene, frame = render_object_view(
        sim_world,
        placed_at_state(placed, physics),
        rng,
        n_points,
        distractors=[*arm_meshes(physics), *extra],
        **kw,
    )
    scene.meta["arm_q_rad"] = [round(float(v), 9) for v in physics.arm_q]
    scene.meta["physics_time_s"] = round(physics.time_s, 6)
    return scene, frame


def arm_pixel_mask(
    frame: RGBDFrame,
    meshes: Sequence[trimesh.Trimesh],
    *,
    intrinsics: CameraIntrinsics | None = None,
) -> np.ndarray:
    """(H,W) True where ``frame`` shows one of ``meshes`` (base frame, e.g.
    :func:`arm_meshes` at the frame's state): the meshes alone are cast along the frame's
    rays and a pixel is theirs when their hit is the surface the frame rendered there.

    ``intrinsics``: the camera the frame was rendered with; with a lab's errors that is
    ``SimWorld.true_depth_intrinsics`` (the frame reports the nominal one). Default: the
    frame's own.
    """
    import open3d as o3d

    K = intrinsics or frame.intrinsics
    depth = np.asarray(frame.depth_clean_m, dtype=np.float64).reshape(-1)
    if not meshes:
        return np.zeros((K.height, K.width), dtype=bool)
    scene = o3d.t.geometry.RaycastingScene()
    for mesh in meshes:
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
        )
    R, t = frame.world_T_camera[:3, :3], frame.world_T_camera[:3, 3]
    dirs = K.ray_directions().reshape(-1, 3) @ R.T
    rays = np.empty((len(dirs), 6), dtype=np.float32)
    rays[:, :3] = t
    rays[:, 3:] = dirs
    t_hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    mask = np.isfinite(t_hit) & (depth > 0) & (np.abs(t_hit - depth) < _MASK_TOLERANCE_M)
    return mask.reshape(K.height, K.width)


@contextmanager
def at_state(
    physics: PhysicsWorld, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray
) -> Iterator[PhysicsWorld]:
    """The world set to a recorded state (``mj_forward`` run on it) for the ``with`` block,
    then put back exactly as it was (every field of its data: the next step is the step it
    would have taken)."""
    import mujoco

    m, d = physics.model, physics.data
    qpos, qvel, act = (np.asarray(a, dtype=float).reshape(-1) for a in (qpos, qvel, act))
    if (len(qpos), len(qvel), len(act)) != (m.nq, m.nv, m.na):
        raise InputError(
            f"state sizes {len(qpos)}, {len(qvel)}, {len(act)} do not fit the model "
            f"(nq {m.nq}, nv {m.nv}, na {m.na})",
            key="state",
        )
    saved = mujoco.MjData(m)
    mujoco.mj_copyData(saved, m, d)
    try:
        d.qpos[:], d.qvel[:], d.act[:] = qpos, qvel, act
        mujoco.mj_forward(m, d)
        yield physics
    finally:
        mujoco.mj_copyData(d, m, saved)
