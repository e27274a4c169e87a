"""Depth, colour and exact labels of an articulated object on a table, by CPU ray casting.

Frames: ``world`` has z up with the table top at the object's base height; the object is
placed by ``world_T_object``; the camera frame is OpenCV (x right, y down, z forward).
A pixel (u, v) (integer = pixel centre) sees along K^-1 (u, v, 1); depth is the z of the hit.

Labels come from the exact geometry: for every pixel the hit triangle and its barycentric
coordinates give the hit point on the part's own mesh, in the part's canonical frame, so
its NPCS coordinate is exact; noise (:mod:`yoeo_robot.synth.noise`) only moves the
observed point. Flying pixels (mixed depth at edges) float between two surfaces, so they
are dropped from the object and its parts: they stay in the cloud as background
(semantic 0, instance -1, object_mask False), as the clutter a real sensor gives.

An occluder (:func:`occluder_meshes`, ``render_rgbd(occluder=True)``) is a chain of
cylinders like a robot arm reaching toward the object, between the camera and the object:
it hides some of the object and its own points are background.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import InputError, RuntimeFailure
from yoeo_robot.geometry import invert, make_T, transform_points
from yoeo_robot.parts import JointType
from yoeo_robot.scene import FORMAT_VERSION, Scene
from yoeo_robot.synth.articulated import ArticulatedObject
from yoeo_robot.synth.noise import DepthNoise, StereoNoise, apply_depth_noise, apply_stereo_noise
from yoeo_robot.synth.sampling import sample_indices
from yoeo_robot.synth.shapes import box_lohi, cylinder, sphere

__all__ = [
    "GENERATOR",
    "EmptyView",
    "PartArrays",
    "RGBDFrame",
    "frame_to_scene",
    "look_at",
    "occluder_meshes",
    "part_arrays",
    "render_rgbd",
    "render_view",
    "sample_camera_pose",
]

GENERATOR = "yoeo_robot.synth"

_BODY = -1
_BACKGROUND = -2


def _rotate(vectors: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``vectors @ R.T`` for (N,3) arrays by columns: a threaded BLAS product of this shape
    is slow on a busy CPU, three scaled adds are not."""
    return vectors[:, 0:1] * R[:, 0] + vectors[:, 1:2] * R[:, 1] + vectors[:, 2:3] * R[:, 2]


class EmptyView(RuntimeFailure):
    """A rendered view with no depth returns near the object (the camera pointed past it,
    or everything out of the sensor's range)."""


@dataclass(frozen=True)
class PartArrays:
    """Per-part labels in the camera frame, as the scene format stores them (K rows)."""

    part_class: np.ndarray
    part_R: np.ndarray
    part_t: np.ndarray
    part_scale: np.ndarray
    part_size: np.ndarray
    joint_type: np.ndarray
    joint_origin: np.ndarray
    joint_axis: np.ndarray
    joint_state: np.ndarray


@dataclass(frozen=True)
class RGBDFrame:
    """One rendered view: images (H,W,...) and the labels of the object seen.

    ``depth_m`` is the noisy sensor depth (0 = no return), ``depth_clean_m`` the exact hit
    depth (0 = nothing hit); ``instance`` is the part index hit (-1 elsewhere),
    ``semantic`` its class (0 elsewhere), ``npcs`` its exact NPCS coordinate (0 elsewhere),
    ``object_mask`` True on the object's body and parts, ``flying`` marks mixed-depth pixels.
    """

    color: np.ndarray
    depth_m: np.ndarray
    depth_clean_m: np.ndarray
    semantic: np.ndarray
    instance: np.ndarray
    npcs: np.ndarray
    object_mask: np.ndarray
    flying: np.ndarray
    intrinsics: CameraIntrinsics
    world_T_camera: np.ndarray
    world_T_object: np.ndarray
    parts: PartArrays
    object_bounds_world: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)


def look_at(
    eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0), roll_rad: float = 0.0
) -> np.ndarray:
    """``world_T_camera`` for an OpenCV camera at ``eye`` looking at ``target`` (world, m)."""
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    if roll_rad:
        c, s = np.cos(roll_rad), np.sin(roll_rad)
        R = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return make_T(R, eye)


def sample_camera_pose(
    obj: ArticulatedObject,
    rng: np.random.Generator,
    *,
    world_T_object: np.ndarray | None = None,
    intrinsics: CameraIntrinsics | None = None,
    distance_m: tuple[float, float] = (0.5, 1.5),
    azimuth_deg: tuple[float, float] = (-75.0, 75.0),
    elevation_deg: tuple[float, float] = (10.0, 60.0),
    roll_deg: float = 3.0,
    far_fit: float | None = None,
) -> np.ndarray:
    """A ``world_T_camera`` on the object's front hemisphere, looking at it.

    Azimuth 0 is straight in front (the object's -y side), elevation above the horizon.
    The distance is drawn from ``distance_m`` [m], stretched for objects too large to fit
    the field of view from there (up to 3 m). The aim point is the object's box centre
    plus a jitter of 10% of its size, with up to ``roll_deg`` of camera roll. ``far_fit``
    caps the distance at that many times the one at which the object fills the view, so a
    small object is not drawn from so far that it covers a few dozen pixels.
    """
    world_T_object = np.eye(4) if world_T_object is None else np.asarray(world_T_object, float)
    intrinsics = intrinsics or CameraIntrinsics()
    bounds = obj.bounds()
    centre = bounds.mean(axis=0)
    radius = float(np.linalg.norm(bounds[1] - bounds[0]) / 2.0)
    fit = radius / np.tan(intrinsics.half_fov_rad) * 1.05
    d_lo = float(np.clip(max(distance_m[0], 0.6 * fit), distance_m[0], 3.0))
    d_hi = float(np.clip(max(distance_m[1], 1.0 * fit), d_lo, 3.0))
    if far_fit is not None:
        d_hi = max(d_lo, min(d_hi, far_fit * fit))
    d = rng.uniform(d_lo, d_hi)
    az = np.radians(rng.uniform(*azimuth_deg))
    el = np.radians(rng.uniform(*elevation_deg))
    direction = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    target = centre + rng.uniform(-0.1, 0.1, size=3) * (bounds[1] - bounds[0])
    eye = target + d * direction
    roll = np.radians(rng.uniform(-roll_deg, roll_deg))
    object_T_camera = look_at(eye, target, roll_rad=roll)
    return world_T_object @ object_T_camera


def part_arrays(obj: ArticulatedObject, camera_T_object: np.ndarray) -> PartArrays:
    """The object's per-part labels at its current joint values, in the camera frame."""
    poses = obj.part_poses()
    K = len(obj.parts)
    out = {
        "part_class": np.zeros(K, np.int16),
        "part_R": np.zeros((K, 3, 3), np.float32),
        "part_t": np.zeros((K, 3), np.float32),
        "part_scale": np.zeros(K, np.float32),
        "part_size": np.zeros((K, 3), np.float32),
        "joint_type": np.zeros(K, np.int8),
        "joint_origin": np.zeros((K, 3), np.float32),
        "joint_axis": np.zeros((K, 3), np.float32),
        "joint_state": np.zeros(K, np.float32),
    }
    states = obj.joint_states
    R_co = camera_T_object[:3, :3]
    for k, (part, pose) in enumerate(zip(obj.parts, poses, strict=True)):
        camera_T_part = camera_T_object @ pose
        out["part_class"][k] = part.class_id
        out["part_R"][k] = camera_T_part[:3, :3]
        out["part_t"][k] = camera_T_part[:3, 3]
        out["part_scale"][k] = part.scale
        out["part_size"][k] = part.extents
        out["joint_type"][k] = part.joint.joint_type
        out["joint_state"][k] = states[k]
        if part.joint.joint_type != JointType.fixed:
            origin, axis = obj.joint_world(k)
            out["joint_origin"][k] = R_co @ origin + camera_T_object[:3, 3]
            out["joint_axis"][k] = R_co @ axis
    return PartArrays(**out)


@dataclass
class _Geometry:
    vertices_world: np.ndarray
    faces: np.ndarray
    part: int
    color: tuple[int, int, int]
    occluder: bool = False


def _random_distractors(
    rng: np.random.Generator, count: int, footprint: np.ndarray, table_z: float
) -> list[tuple[trimesh.Trimesh, tuple[int, int, int]]]:
    """``count`` boxes, cylinders and spheres on the table beside the object's footprint."""
    centre = footprint.mean(axis=0)
    reach = float(np.linalg.norm(footprint[1] - footprint[0]) / 2.0)
    out = []
    for _ in range(count):
        kind = int(rng.integers(3))
        size = rng.uniform(0.03, 0.18, size=3)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        dist = reach + 0.6 * float(size.max()) + rng.uniform(0.03, 0.35)
        x, y = centre + dist * np.array([np.cos(angle), np.sin(angle)])
        if kind == 0:
            mesh = box_lohi((-size[0] / 2, -size[1] / 2, 0.0), (size[0] / 2, size[1] / 2, size[2]))
            mesh.apply_transform(
                make_T(
                    trimesh.transformations.rotation_matrix(rng.uniform(0, np.pi), (0, 0, 1))[
                        :3, :3
                    ]
                )
            )
        elif kind == 1:
            mesh = cylinder(size[0] / 2, size[2], (0.0, 0.0, size[2] / 2))
        else:
            mesh = sphere(size[0] / 2, (0.0, 0.0, size[0] / 2))
        mesh.apply_translation((x, y, table_z))
        rgb = tuple(int(c) for c in rng.integers(30, 230, size=3))
        out.append((mesh, rgb))
    return out


def _segment_points(a: np.ndarray, b: np.ndarray, n: int = 12) -> np.ndarray:
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def occluder_meshes(
    rng: np.random.Generator, eye: np.ndarray, bounds: np.ndarray, attempts: int = 8
) -> list[trimesh.Trimesh]:
    """An arm-like chain of cylinders between a camera at ``eye`` and an object's ``bounds``
    (2,3) (world frame, m), its end 2-12 cm in front of the object's box; [] when none fits.

    The chain starts at a point of the box pushed out toward the camera, then runs two or
    three links (4-6 cm thick, 12-35 cm long) away from the object, sideways and toward the
    camera, like a forearm and upper arm reaching in. It never enters the object's box
    (grown by its radius) and stays 25 cm from the camera.
    """
    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    eye = np.asarray(eye, dtype=float)
    for _ in range(attempts):
        start = lo + rng.uniform(0.15, 0.85, size=3) * (hi - lo)
        view = eye - start
        dist = float(np.linalg.norm(view))
        if dist < 0.4:
            return []
        view /= dist
        # leave the box along the view ray (slab method), then stand off 2-12 cm
        with np.errstate(divide="ignore"):
            t_exit = np.min(np.where(view > 0, (hi - start) / view, (lo - start) / view))
        wrist = start + (float(t_exit) + rng.uniform(0.02, 0.12)) * view
        side = np.cross(view, rng.normal(size=3))
        side /= np.linalg.norm(side)
        radii = sorted(rng.uniform(0.02, 0.03, size=int(rng.integers(2, 4))))
        joints = [wrist]
        direction = side
        for _link in radii:
            direction = direction + rng.uniform(0.2, 0.8) * view + 0.3 * rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            joints.append(joints[-1] + rng.uniform(0.12, 0.35) * direction)
        grown_lo, grown_hi = lo - radii[-1] - 0.01, hi + radii[-1] + 0.01
        links = list(itertools.pairwise(joints))
        samples = np.vstack([_segment_points(a, b) for a, b in links])
        inside = np.all((samples > grown_lo) & (samples < grown_hi), axis=1)
        if inside.any() or np.min(np.linalg.norm(samples - eye, axis=1)) < 0.25:
            continue
        meshes = []
        for radius, (a, b) in zip(radii, links, strict=True):
            length = float(np.linalg.norm(b - a))
            meshes.append(cylinder(radius, length, (a + b) / 2, axis=b - a, sections=16))
            meshes.append(sphere(radius * 1.1, a))
        return meshes
    return []


def _scene_geometries(
    obj: ArticulatedObject,
    world_T_object: np.ndarray,
    rng: np.random.Generator,
    table: bool,
    distractors: int | Sequence[trimesh.Trimesh],
    occluder_eye: np.ndarray | None = None,
) -> tuple[list[_Geometry], np.ndarray]:
    geoms = [
        _Geometry(
            transform_points(world_T_object, obj.body.vertices),
            np.asarray(obj.body.faces),
            _BODY,
            obj.body_color,
        )
    ]
    for k, (part, pose) in enumerate(zip(obj.parts, obj.part_poses(), strict=True)):
        world_T_part = world_T_object @ pose
        geoms.append(
            _Geometry(
                transform_points(world_T_part, part.mesh.vertices),
                np.asarray(part.mesh.faces),
                k,
                part.color,
            )
        )
    allv = np.vstack([g.vertices_world for g in geoms])
    bounds = np.stack([allv.min(axis=0), allv.max(axis=0)])
    table_z = float(world_T_object[2, 3])
    if table:
        half = rng.uniform(0.5, 1.2, size=2) + (bounds[1, :2] - bounds[0, :2]) / 2
        offset = rng.uniform(-0.3, 0.3, size=2) * half
        c = bounds.mean(axis=0)[:2] + offset
        top = box_lohi(
            (c[0] - half[0], c[1] - half[1], table_z - 0.04),
            (c[0] + half[0], c[1] + half[1], table_z),
        )
        rgb = tuple(int(v) for v in rng.integers(60, 220, size=3))
        geoms.append(_Geometry(np.asarray(top.vertices), np.asarray(top.faces), _BACKGROUND, rgb))
    if isinstance(distractors, int):
        extra = _random_distractors(rng, distractors, bounds[:, :2], table_z)
    else:
        extra = [(m, (128, 128, 128)) for m in distractors]
    if occluder_eye is not None:
        rgb = tuple(int(v) for v in rng.integers(40, 200, size=3))
        for mesh in occluder_meshes(rng, occluder_eye, bounds):
            geoms.append(
                _Geometry(np.asarray(mesh.vertices), np.asarray(mesh.faces), _BACKGROUND, rgb, True)
            )
    for mesh, rgb in extra:
        geoms.append(_Geometry(np.asarray(mesh.vertices), np.asarray(mesh.faces), _BACKGROUND, rgb))
    return geoms, bounds


def render_rgbd(
    obj: ArticulatedObject,
    world_T_camera: np.ndarray,
    intrinsics: CameraIntrinsics | None = None,
    rng: np.random.Generator | None = None,
    *,
    noise: DepthNoise | StereoNoise | None = None,
    world_T_object: np.ndarray | None = None,
    table: bool = True,
    distractors: int | Sequence[trimesh.Trimesh] = 2,
    threads: int = 0,
    occluder: bool = False,
) -> RGBDFrame:
    """Ray-cast one view of ``obj`` (at its current joint values) placed at ``world_T_object``.

    ``table`` adds a large box whose top is at the object's base height; ``distractors``
    is a count of random shapes set on the table beside the object, or a list of meshes
    (world frame); ``occluder`` puts an arm-like chain between the camera and the object
    (:func:`occluder_meshes`; none when none fits). All of them are background. ``noise``
    defaults to :class:`DepthNoise` (); pass ``DepthNoise.none()`` for exact depth, or a
    :class:`StereoNoise` for the active-stereo sensor. ``threads`` caps Open3D's
    ray-casting threads (0 = all cores).
    """
    import open3d as o3d

    intrinsics = intrinsics or CameraIntrinsics()
    rng = rng if rng is not None else np.random.default_rng(0)
    noise = noise if noise is not None else DepthNoise()
    world_T_object = np.eye(4) if world_T_object is None else np.asarray(world_T_object, float)
    world_T_camera = np.asarray(world_T_camera, dtype=float)
    eye = world_T_camera[:3, 3] if occluder else None
    geoms, bounds = _scene_geometries(obj, world_T_object, rng, table, distractors, eye)
    n_occluder = sum(1 for g in geoms if g.occluder)

    scene = o3d.t.geometry.RaycastingScene()
    id_to_geom: dict[int, int] = {}
    for i, g in enumerate(geoms):
        gid = scene.add_triangles(
            o3d.core.Tensor(g.vertices_world.astype(np.float32)),
            o3d.core.Tensor(g.faces.astype(np.uint32)),
        )
        id_to_geom[int(gid)] = i

    H, W = intrinsics.height, intrinsics.width
    dirs_cam = intrinsics.ray_directions().reshape(-1, 3)
    R_wc = world_T_camera[:3, :3]
    dirs_world = _rotate(dirs_cam, R_wc)
    rays_np = np.empty((len(dirs_world), 6), dtype=np.float32)
    rays_np[:, :3] = world_T_camera[:3, 3]
    rays_np[:, 3:] = dirs_world
    rays = o3d.core.Tensor(rays_np)
    result = scene.cast_rays(rays, nthreads=threads)
    t_hit = result["t_hit"].numpy().astype(np.float64)
    geometry_ids = result["geometry_ids"].numpy()
    prim = result["primitive_ids"].numpy().astype(np.int64)
    uvs = result["primitive_uvs"].numpy().astype(np.float64)
    normals = result["primitive_normals"].numpy().astype(np.float64)

    hit = np.isfinite(t_hit)
    lookup = np.full(max(id_to_geom) + 2, -1, dtype=np.int64)
    for gid, i in id_to_geom.items():
        lookup[gid] = i
    geom_index = np.full(H * W, -1, dtype=np.int64)
    geom_index[hit] = lookup[np.minimum(geometry_ids[hit], len(lookup) - 1)]
    part_of_geom = np.array([g.part for g in geoms], dtype=np.int64)
    who = np.full(H * W, _BACKGROUND, dtype=np.int64)
    who[hit] = part_of_geom[geom_index[hit]]

    depth_clean = np.where(hit, t_hit, 0.0)
    semantic = np.zeros(H * W, np.int16)
    instance = np.full(H * W, -1, np.int16)
    npcs = np.zeros((H * W, 3), np.float32)
    object_mask = hit & (who >= _BODY)
    for k, part in enumerate(obj.parts):
        sel = np.flatnonzero(who == k)
        if sel.size == 0:
            continue
        bary = np.clip(uvs[sel], 0.0, 1.0)
        over = bary.sum(axis=1, keepdims=True)
        bary = np.where(over > 1.0, bary / over, bary)
        tri = part.mesh.vertices[part.mesh.faces[prim[sel]]]
        local = (
            (1.0 - bary[:, 0:1] - bary[:, 1:2]) * tri[:, 0]
            + bary[:, 0:1] * tri[:, 1]
            + bary[:, 1:2] * tri[:, 2]
        )
        semantic[sel] = part.class_id
        instance[sel] = k
        npcs[sel] = (local / part.scale).astype(np.float32)

    normals_cam = _rotate(normals, R_wc.T)
    dot = np.einsum("ij,ij->i", normals_cam, dirs_cam)
    incidence = np.abs(dot) / np.sqrt(np.einsum("ij,ij->i", dirs_cam, dirs_cam))
    incidence = np.where(hit, incidence, 1.0)
    apply = apply_stereo_noise if isinstance(noise, StereoNoise) else apply_depth_noise
    noisy = apply(depth_clean.reshape(H, W), incidence.reshape(H, W), intrinsics.fx, noise, rng)

    albedo = np.array([g.color for g in geoms], dtype=np.float64)
    shade = 0.3 + 0.7 * incidence
    rgb = np.full((H * W, 3), 35.0)
    rgb[hit] = albedo[geom_index[hit]] * shade[hit, None]
    rgb += rng.normal(0.0, 2.5, size=rgb.shape)
    color = np.clip(np.round(rgb), 0, 255).astype(np.uint8).reshape(H, W, 3)

    camera_T_object = invert(world_T_camera) @ world_T_object
    return RGBDFrame(
        color=color,
        depth_m=noisy.depth_m,
        depth_clean_m=depth_clean.reshape(H, W).astype(np.float32),
        semantic=semantic.reshape(H, W),
        instance=instance.reshape(H, W),
        npcs=npcs.reshape(H, W, 3),
        object_mask=object_mask.reshape(H, W),
        flying=noisy.flying,
        intrinsics=intrinsics,
        world_T_camera=world_T_camera,
        world_T_object=world_T_object,
        parts=part_arrays(obj, camera_T_object),
        object_bounds_world=bounds,
        meta={"category": obj.category, "noise": noise.to_dict()}
        | ({"occluder": n_occluder} if occluder else {}),
    )


def frame_to_scene(
    frame: RGBDFrame,
    rng: np.random.Generator,
    *,
    n_points: int = 16384,
    sampling: str = "fps",
    crop_margin_m: float | None = 0.05,
    meta: dict[str, Any] | None = None,
) -> Scene:
    """The labelled point cloud of a rendered frame, as a :class:`Scene` (camera frame).

    Points are back-projected from the noisy depth; with ``crop_margin_m`` only points
    within the object's world box grown by that margin [m] (at most a quarter of the
    object's largest extent) are kept; some table and distractor points stay as
    background. Then ``n_points`` are chosen by ``sampling``.
    """
    if n_points < 1:
        raise InputError(f"must be >= 1, got {n_points}", key="n_points")
    depth = frame.depth_m.reshape(-1).astype(np.float64)
    valid = depth > 0
    dirs = frame.intrinsics.ray_directions().reshape(-1, 3)
    idx = np.flatnonzero(valid)
    points = dirs[idx] * depth[idx, None]
    margin = None
    if crop_margin_m is not None:
        size = float(np.max(frame.object_bounds_world[1] - frame.object_bounds_world[0]))
        margin = min(float(crop_margin_m), 0.25 * size)
        world = _rotate(points, frame.world_T_camera[:3, :3]) + frame.world_T_camera[:3, 3]
        lo = frame.object_bounds_world[0] - margin
        hi = frame.object_bounds_world[1] + margin
        inside = np.all((world >= lo) & (world <= hi), axis=1)
        idx, points = idx[inside], points[inside]
    if len(points) == 0:
        raise EmptyView(
            f"the {frame.meta.get('category', 'object')} view has no depth returns near the "
            "object (camera pointing away, or everything out of range)"
        )
    pick = sample_indices(points, n_points, sampling, rng)
    idx, points = idx[pick], points[pick]

    flying = frame.flying.reshape(-1)[idx]
    semantic = frame.semantic.reshape(-1)[idx].copy()
    instance = frame.instance.reshape(-1)[idx].copy()
    npcs = frame.npcs.reshape(-1, 3)[idx].copy()
    object_mask = frame.object_mask.reshape(-1)[idx].copy()
    semantic[flying] = 0
    instance[flying] = -1
    npcs[flying] = 0.0
    object_mask[flying] = False
    colors = frame.color.reshape(-1, 3)[idx]

    info = {
        "generator": GENERATOR,
        "format_version": FORMAT_VERSION,
        "sampling": sampling,
        "crop_margin_m": margin,
        "valid_pixels": int(valid.sum()),
        "world_T_camera": np.round(frame.world_T_camera, 9).tolist(),
        "world_T_object": np.round(frame.world_T_object, 9).tolist(),
        "image_size": [frame.intrinsics.width, frame.intrinsics.height],
        **frame.meta,
        **(meta or {}),
    }
    # Meta must survive a JSON round trip unchanged (it is stored as JSON text).
    info = json.loads(json.dumps(info, sort_keys=True))
    p = frame.parts
    return Scene(
        points=points.astype(np.float32),
        semantic=semantic,
        instance=instance,
        npcs=npcs,
        part_class=p.part_class,
        part_R=p.part_R,
        part_t=p.part_t,
        part_scale=p.part_scale,
        part_size=p.part_size,
        joint_type=p.joint_type,
        joint_origin=p.joint_origin,
        joint_axis=p.joint_axis,
        joint_state=p.joint_state,
        meta=info,
        colors=colors,
        object_mask=object_mask,
        intrinsics=frame.intrinsics.matrix.astype(np.float32),
    )


def render_view(
    obj: ArticulatedObject,
    world_T_camera: np.ndarray,
    intrinsics: CameraIntrinsics | None = None,
    rng: np.random.Generator | None = None,
    *,
    noise: DepthNoise | StereoNoise | None = None,
    world_T_object: np.ndarray | None = None,
    table: bool = True,
    distractors: int | Sequence[trimesh.Trimesh] = 2,
    occluder: bool = False,
    n_points: int = 16384,
    sampling: str = "fps",
    crop_margin_m: float | None = 0.05,
    meta: dict[str, Any] | None = None,
    threads: int = 0,
) -> Scene:
    """Render one view and return its labelled cloud.

    See :func:`render_rgbd` (rendering, noise) and :func:`frame_to_scene` (points, labels).
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    frame = render_rgbd(
        obj,
        world_T_camera,
        intrinsics,
        rng,
        noise=noise,
        world_T_object=world_T_object,
        table=table,
        distractors=distractors,
        threads=threads,
        occluder=occluder,
    )
    return frame_to_scene(
        frame, rng, n_points=n_points, sampling=sampling, crop_margin_m=crop_margin_m, meta=meta
    )
