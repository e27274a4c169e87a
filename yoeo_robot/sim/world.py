"""The simulated workspace: a table-mounted arm, a table, a tripod camera and an object.

Frames: the world frame *is* the robot base frame (z up, the base at the origin, the arm's
mounting plane z = 0; the hand at Home points roughly along +x, "in front"). The camera
frame is OpenCV (x right, y down, z forward); its true pose is ``SimWorld.base_T_camera``.

Layout of :func:`default_world`: the table top at z = 0 spans the space in front of the
arm; the workspace (where objects stand and where the calibration board is shown) is
about 0.4-0.7 m in front of the base; the tripod stands at the table's right-hand side
(seen from the arm), about 1.3 m from the workspace, looking across the table at the
workspace and the arm. Objects are turned so their front faces between the arm and the
camera (:func:`place_object`), so the camera sees the parts the arm grasps.

Images:

- :func:`render_object_view` ray-casts the depth view (table and object; the arm is not
  rendered, so it never occludes the object in these views) with sensor noise, aligned to
  the colour camera, and returns the labelled cloud (camera frame) and the frame.
- :func:`render_board_image` draws the ChArUco board attached to the arm's tool (at the
  true mount) into the colour camera: OpenCV's board image projected through the plane
  homography (2x supersampled, area-filtered), shaded by a directional light, composited
  over a ray-traced table/floor background, then blurred, lit (gain, offset, gradient) and
  noised. The arm itself is not drawn (it stands behind the board in calibration poses).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from yoeo_robot.camera import DEFAULT_INTRINSICS, CameraIntrinsics, aligned_depth_intrinsics
from yoeo_robot.errors import InputError
from yoeo_robot.geometry import invert, make_T, rotation_about, transform_points
from yoeo_robot.scene import Scene
from yoeo_robot.sim.lab import LabErrors, LabErrorSpec, draw_lab_errors, true_tool_pose
from yoeo_robot.synth.articulated import ArticulatedObject
from yoeo_robot.synth.noise import DepthNoise
from yoeo_robot.synth.render import RGBDFrame, look_at

__all__ = [
    "DEFAULT_INTRINSICS",
    "SUPERSAMPLE",
    "Lighting",
    "PlacedObject",
    "Placement",
    "SimWorld",
    "TableSpec",
    "aligned_depth_intrinsics",
    "board_view",
    "default_world",
    "place_object",
    "render_board_image",
    "render_object_view",
    "true_tool_T_board",
]

SUPERSAMPLE = 2
"""The board is drawn at this many times the image resolution, then area-filtered."""


@dataclass(frozen=True)
class TableSpec:
    """The table: its top at ``top_z_m`` (base frame) over the rectangle ``x_range_m`` x
    ``y_range_m`` [m], ``thickness_m`` thick, colour ``color_rgb``."""

    top_z_m: float = 0.0
    x_range_m: tuple[float, float] = (-0.25, 1.10)
    y_range_m: tuple[float, float] = (-0.90, 0.60)
    thickness_m: float = 0.04
    color_rgb: tuple[int, int, int] = (168, 132, 96)

    def mesh(self):
        """The table top as a box mesh (trimesh, base frame)."""
        from yoeo_robot.synth.shapes import box_lohi

        return box_lohi(
            (self.x_range_m[0], self.y_range_m[0], self.top_z_m - self.thickness_m),
            (self.x_range_m[1], self.y_range_m[1], self.top_z_m),
        )


@dataclass(frozen=True)
class Lighting:
    """Light and camera response of the colour images.

    Attributes:
        light_direction: unit vector toward the (distant) light, base frame.
        ambient: share of the light that does not depend on the surface angle (0..1).
        gain_range: per-image exposure gain (uniform).
        offset_range: per-image black-level offset [DN] (uniform).
        gradient_max: largest relative brightness change across the image (a linear ramp
            in a random direction; 0.2 = +-20 % at the image edges).
        blur_sigma_px: per-image Gaussian blur sigma range [px] (focus, motion).
        read_noise_dn: standard deviation of the additive noise [DN].
        shot_noise_gain: variance of the signal-dependent noise per DN of signal.
    """

    light_direction: tuple[float, float, float] = (-0.3, -0.4, 0.87)
    ambient: float = 0.45
    gain_range: tuple[float, float] = (0.75, 1.15)
    offset_range: tuple[float, float] = (-12.0, 12.0)
    gradient_max: float = 0.2
    blur_sigma_px: tuple[float, float] = (0.4, 1.0)
    read_noise_dn: float = 2.0
    shot_noise_gain: float = 0.05

    @classmethod
    def clean(cls) -> Lighting:
        """Even light, no blur, no noise (for exact checks)."""
        return cls(
            gain_range=(1.0, 1.0),
            offset_range=(0.0, 0.0),
            gradient_max=0.0,
            blur_sigma_px=(0.0, 0.0),
            read_noise_dn=0.0,
            shot_noise_gain=0.0,
        )


@dataclass(frozen=True)
class Placement:
    """Where :func:`place_object` puts objects.

    Attributes:
        x_range_m, y_range_m: the centre of the object's front face is drawn uniformly in
            this rectangle of the base frame [m].
        facing_camera_weight: the front faces the bisector of the directions to the arm and
            to the camera weighted by this (0 = straight at the arm, 1 = at the camera).
        yaw_jitter_deg: uniform jitter of that facing direction [deg].
        reach_m: the target part (or, without one, the front face) must lie within this
            distance of the arm's shoulder [m].
        max_attempts: placements tried before giving up.
    """

    x_range_m: tuple[float, float] = (0.42, 0.62)
    y_range_m: tuple[float, float] = (-0.40, -0.10)
    facing_camera_weight: float = 0.5
    yaw_jitter_deg: float = 10.0
    reach_m: float = 0.75
    max_attempts: int = 30


@dataclass(frozen=True, eq=False)
class SimWorld:
    """The simulated workspace (immutable; objects live in :class:`PlacedObject`).

    Attributes:
        robot: robot model name (``j2n6s300`` ...), its base at the world origin.
        table: the table in front of the arm.
        base_T_camera: the TRUE pose of the tripod colour camera (4,4): maps camera-frame
            points to the base frame. A calibration is measured against it.
        intrinsics: the colour camera (pinhole, no distortion).
        depth_intrinsics: the depth image, aligned to the colour camera (same frame,
            lower resolution).
        lighting: light and camera response of the colour images.
        depth_noise: the depth sensor's noise model.
        placement: where objects are put.
        board_mount_error: ``nominal_T_true`` of the calibration board mount (4,4): the true
            ``tool_T_board`` is the nominal one times this (a few mm and about a degree,
            as when a plate is screwed on by hand).
        camera_serial: the simulated camera's serial number.
        seed: the seed this world was made from.
        lab: a lab's errors (:mod:`yoeo_robot.sim.lab`): the arm's true geometry, the
            cameras' TRUE intrinsics and depth scale, extra image noise, object physics.
            ``intrinsics`` and ``depth_intrinsics`` stay the NOMINAL cameras (what the
            pipeline, the calibration and a capture report); the renders use the true
            ones. :meth:`LabErrors.none` (the default) is the exact world.
    """

    robot: str
    table: TableSpec
    base_T_camera: np.ndarray
    intrinsics: CameraIntrinsics
    depth_intrinsics: CameraIntrinsics
    lighting: Lighting = field(default_factory=Lighting)
    depth_noise: DepthNoise = field(default_factory=DepthNoise)
    placement: Placement = field(default_factory=Placement)
    board_mount_error: np.ndarray = field(default_factory=lambda: np.eye(4))
    camera_serial: str = "sim-tripod"
    seed: int = 0
    lab: LabErrors = field(default_factory=LabErrors.none)

    @property
    def camera_position(self) -> np.ndarray:
        """The camera centre in the base frame (3,) [m]."""
        return np.asarray(self.base_T_camera[:3, 3], dtype=float)

    @property
    def true_intrinsics(self) -> CameraIntrinsics:
        """The colour camera's TRUE intrinsics (the lab's, else the nominal ones)."""
        return self.lab.color_intrinsics or self.intrinsics

    @property
    def true_depth_intrinsics(self) -> CameraIntrinsics:
        """The aligned depth image's TRUE intrinsics (the lab's, else the nominal ones)."""
        return self.lab.depth_intrinsics or self.depth_intrinsics

    @property
    def camera_T_base(self) -> np.ndarray:
        """Inverse of ``base_T_camera``."""
        return invert(self.base_T_camera)

    def with_lighting(self, lighting: Lighting) -> SimWorld:
        """The same world under other lighting."""
        return replace(self, lighting=lighting)

    def describe(self) -> dict:
        """Plain values for metadata."""
        return {
            "robot": self.robot,
            "base_T_camera": np.round(self.base_T_camera, 9).tolist(),
            "camera_serial": self.camera_serial,
            "image_size": [self.intrinsics.width, self.intrinsics.height],
            "depth_image_size": [self.depth_intrinsics.width, self.depth_intrinsics.height],
            "table_top_z_m": self.table.top_z_m,
            "seed": self.seed,
            "lab_errors": None if self.lab.is_none else self.lab.describe(),
        }


WORKSPACE_CENTRE = np.array([0.52, -0.25, 0.20])
"""Middle of the default workspace in the base frame [m]: what the camera looks at."""

_CAMERA_EYE = np.array([0.10, -1.30, 0.85])


def _small_motion(rng: np.random.Generator, sigma_m: float, sigma_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    angle = math.radians(sigma_deg) * rng.normal()
    return make_T(rotation_about(axis, angle), rng.normal(0.0, sigma_m, size=3))


def default_world(
    seed: int = 0,
    *,
    intrinsics: CameraIntrinsics | None = None,
    lab: LabErrorSpec | None = None,
) -> SimWorld:
    """The default workspace (see the module docstring), perturbed by ``seed``.

    The tripod's position varies by a few centimetres and its aim by a few degrees with the
    seed; the board mount error is drawn too (about 3 mm and 1 deg per axis). The colour
    camera is a 1280x720 pinhole like a RealSense D435's colour stream (fx about 910 px)
    unless ``intrinsics`` is given. With ``lab`` a lab's errors are drawn from the seed
    (:func:`~yoeo_robot.sim.lab.draw_lab_errors`, its own rng stream: everything else is
    the same world); None is the exact world.
    """
    rng = np.random.default_rng([seed, 7341])
    colour = intrinsics or DEFAULT_INTRINSICS
    eye = _CAMERA_EYE + rng.uniform(-0.04, 0.04, size=3)
    target = WORKSPACE_CENTRE + rng.uniform(-0.04, 0.04, size=3)
    base_T_camera = look_at(eye, target, roll_rad=math.radians(rng.uniform(-2.0, 2.0)))
    mount_error = _small_motion(rng, 0.003, 1.0)
    depth = aligned_depth_intrinsics(colour)
    errors = (
        LabErrors.none()
        if lab is None
        else draw_lab_errors(lab, seed, intrinsics=colour, depth_intrinsics=depth)
    )
    return SimWorld(
        robot="j2n6s300",
        table=TableSpec(),
        base_T_camera=base_T_camera,
        intrinsics=colour,
        depth_intrinsics=depth,
        board_mount_error=mount_error,
        seed=int(seed),
        lab=errors,
    )


# ---------------------------------------------------------------------------- objects


@dataclass(eq=False)
class PlacedObject:
    """An articulated object standing on the table.

    Attributes:
        obj: the object (its joint values are the mutable state: set them to open a part).
        base_T_object: the object frame in the base frame (4,4).
        facing_base: the horizontal direction its front faces (3,), base frame.
        target_part: the index of a part of the required class (None without one).
    """

    obj: ArticulatedObject
    base_T_object: np.ndarray
    facing_base: np.ndarray
    target_part: int | None = None

    @property
    def category(self) -> str:
        return self.obj.category

    def base_T_part(self, k: int) -> np.ndarray:
        """Part ``k``'s canonical (NPCS box) frame in the base frame at its current value."""
        return self.base_T_object @ self.obj.part_pose(k)

    def joint_axis_base(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Part ``k``'s joint axis in the base frame: a point on it [m] and its direction."""
        origin, axis = self.obj.joint_world(k)
        R, t = self.base_T_object[:3, :3], self.base_T_object[:3, 3]
        return R @ origin + t, R @ axis

    def bounds_base(self) -> np.ndarray:
        """Axis-aligned bounds (2,3) of the object (body and parts) in the base frame [m]."""
        points = transform_points(self.base_T_object, self.obj.mesh().vertices)
        return np.stack([points.min(axis=0), points.max(axis=0)])

    def object_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's oriented box: ``base_T_box`` (4,4) and its extents (3,) [m] (the box
        of the current geometry, in the object's axes)."""
        bounds = self.obj.bounds()
        centre = bounds.mean(axis=0)
        return self.base_T_object @ make_T(None, centre), bounds[1] - bounds[0]


def _shoulder(world: SimWorld) -> np.ndarray:
    robot = _robot(world.robot)
    return np.array([0.0, 0.0, robot.spec.dh[0].d_m])


def _facing(world: SimWorld, point: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    to_robot = -point[:2] / max(np.linalg.norm(point[:2]), 1e-9)
    to_camera = world.camera_position[:2] - point[:2]
    to_camera /= max(np.linalg.norm(to_camera), 1e-9)
    w = float(np.clip(world.placement.facing_camera_weight, 0.0, 1.0))
    direction = (1.0 - w) * to_robot + w * to_camera
    if np.linalg.norm(direction) < 1e-9:
        direction = to_robot
    angle = math.atan2(direction[1], direction[0])
    angle += math.radians(rng.uniform(-1.0, 1.0) * world.placement.yaw_jitter_deg)
    return np.array([math.cos(angle), math.sin(angle), 0.0])


def place_object(
    world: SimWorld,
    obj: ArticulatedObject | str | None,
    rng: np.random.Generator,
    *,
    require_class: int | None = None,
) -> PlacedObject:
    """Stand ``obj`` on the table in front of the arm, its front toward the arm/camera side.

    ``obj`` is an :class:`ArticulatedObject`, a category name, or None (a random category);
    for the last two the object is generated with ``require_class`` (see
    :func:`yoeo_robot.synth.objects.generate_object`). With ``require_class`` a part of that
    class is drawn (``target_part``; another one at each try) and its centre is put over a
    point drawn in
    ``world.placement``'s rectangle; without it, the centre of the object's front face. The
    body extends away from the arm. The placement is kept when that point (the part, or a
    point above the front face) lies within ``reach_m`` of the shoulder and the object's
    footprint keeps clear of the arm's base. Raises :class:`InputError` when the object has
    no part of ``require_class`` or no such placement was found.
    """
    if not isinstance(obj, ArticulatedObject):
        from yoeo_robot.synth.objects import generate_object

        obj = generate_object(obj, rng, require_class=require_class)
    matches: list[int | None] = [None]
    if require_class is not None:
        matches = [k for k, p in enumerate(obj.parts) if p.class_id == int(require_class)]
        if not matches:
            raise InputError(
                f"the {obj.category} has no part of class {require_class}", key="require_class"
            )
    spec = world.placement
    bounds = obj.bounds()
    shoulder = _shoulder(world)
    for _ in range(spec.max_attempts):
        target = matches[int(rng.integers(len(matches)))]
        if target is not None:
            # the target part's centre lands on the drawn point: the part, not the body,
            # must be within reach, and large objects then stand further back
            anchor = obj.part_pose(target)[:3, 3].copy()
        else:
            anchor = np.array([(bounds[0, 0] + bounds[1, 0]) / 2.0, bounds[0, 1], 0.0])
        point = np.array([rng.uniform(*spec.x_range_m), rng.uniform(*spec.y_range_m), 0.0])
        facing = _facing(world, point, rng)
        # object -y (its front) onto the facing direction: a turn about z by atan2(fx, -fy)
        yaw = math.atan2(facing[0], -facing[1])
        R = rotation_about(np.array([0.0, 0.0, 1.0]), yaw)
        t = point - R @ anchor
        t[2] = world.table.top_z_m
        base_T_object = make_T(R, t)
        placed = PlacedObject(obj, base_T_object, facing, target)
        check = (
            placed.base_T_part(target)[:3, 3]
            if target is not None
            else t + R @ anchor + np.array([0.0, 0.0, min(0.15, bounds[1, 2] / 2.0)])
        )
        if np.linalg.norm(check - shoulder) > spec.reach_m:
            continue
        if _covers_base(placed):
            continue
        return placed
    raise InputError(
        f"found no placement of the {obj.category} within {spec.reach_m:.2f} m of the shoulder "
        f"in {spec.max_attempts} tries "
        f"(object size {np.round(bounds[1] - bounds[0], 3).tolist()} m)",
        key="placement",
    )


def _covers_base(placed: PlacedObject, radius_m: float = 0.12) -> bool:
    """Whether the object's footprint reaches the arm's base (a disc about the origin)."""
    bounds = placed.obj.bounds()
    origin_object = transform_points(invert(placed.base_T_object), np.zeros((1, 3)))[0]
    nearest = np.clip(origin_object[:2], bounds[0, :2], bounds[1, :2])
    return bool(np.linalg.norm(nearest - origin_object[:2]) < radius_m)


def render_object_view(
    world: SimWorld,
    placed: PlacedObject,
    rng: np.random.Generator,
    n_points: int = 16384,
    *,
    noise: DepthNoise | None = None,
    crop_margin_m: float | None = None,
    sampling: str = "fps",
    distractors: Sequence = (),
    threads: int = 0,
    depth_intrinsics: CameraIntrinsics | None = None,
) -> tuple[Scene, RGBDFrame]:
    """What the tripod camera sees of the table and ``placed``: the labelled cloud (camera
    frame, :class:`~yoeo_robot.scene.Scene`) and the depth/colour frame.

    Depth comes from the world's TRUE depth intrinsics (aligned to the colour camera), with
    ``noise`` (default ``world.depth_noise``) and the lab's depth scale bias; the frame
    reports, and the cloud is deprojected with, the NOMINAL ``world.depth_intrinsics``, so
    the pipeline sees the error a real lab gives (in the exact world the two are the
    same). The arm is not rendered. With
    ``crop_margin_m`` None the cloud holds the whole view (table included, as a segmentation
    stage sees it); a number crops to the object's box grown by that margin [m] (labels
    used, so only for training-style data). ``distractors`` are extra meshes (base frame).
    ``depth_intrinsics`` replaces the nominal ones the frame reports and the cloud is
    deprojected with (a run whose calibration solved the colour intrinsics deprojects the
    aligned depth with those).
    Scene meta holds ``world_T_camera`` = ``base_T_camera`` and ``world_T_object`` =
    ``base_T_object`` (the world frame is the base frame).
    """
    from yoeo_robot.synth.render import frame_to_scene, render_rgbd

    frame = render_rgbd(
        placed.obj,
        world.base_T_camera,
        world.true_depth_intrinsics,
        rng,
        noise=noise if noise is not None else world.depth_noise,
        world_T_object=placed.base_T_object,
        table=False,
        distractors=[world.table.mesh(), *distractors],
        threads=threads,
    )
    reported = world.depth_intrinsics if depth_intrinsics is None else depth_intrinsics
    if (
        world.lab.depth_intrinsics is not None
        or world.lab.depth_scale != 1.0
        or depth_intrinsics is not None
    ):
        frame = replace(
            frame,
            depth_m=(frame.depth_m * world.lab.depth_scale).astype(frame.depth_m.dtype),
            intrinsics=reported,
        )
    scene = frame_to_scene(
        frame,
        rng,
        n_points=n_points,
        sampling=sampling,
        crop_margin_m=crop_margin_m,
        meta={
            "source": "sim",
            "camera_serial": world.camera_serial,
            "world_seed": world.seed,
            "frame": "camera",
        },
    )
    return scene, frame


# ---------------------------------------------------------------------------- board


@functools.lru_cache(maxsize=4)
def _robot(name: str):
    from yoeo_robot.planning.robot import load_robot

    return load_robot(name)


def true_tool_T_board(world: SimWorld, board) -> np.ndarray:
    """The TRUE mount ``tool_T_board`` (4,4): the board file's nominal mount times the
    world's mount error."""
    return board.nominal_tool_T_board() @ world.board_mount_error


def board_view(
    world: SimWorld, q: np.ndarray | None, board, *, base_T_tool: np.ndarray | None = None
) -> np.ndarray:
    """The TRUE ``camera_T_board`` (4,4) with the arm's encoders at ``q`` [rad] (the true
    tool pose of the world's arm, :func:`~yoeo_robot.sim.lab.true_tool_pose`), or with the
    tool truly at ``base_T_tool`` (4,4) (a physics arm's) when that is given."""
    if base_T_tool is None:
        q = np.asarray(q, dtype=float)
        if world.lab.has_kinematic_errors:
            base_T_tool = true_tool_pose(world.robot, q, world.lab)
        else:
            base_T_tool = _robot(world.robot).fk(q)
    return world.camera_T_base @ base_T_tool @ true_tool_T_board(world, board)


def _scaled(intrinsics: CameraIntrinsics, factor: int) -> CameraIntrinsics:
    return CameraIntrinsics(
        width=intrinsics.width * factor,
        height=intrinsics.height * factor,
        fx=intrinsics.fx * factor,
        fy=intrinsics.fy * factor,
        cx=(intrinsics.cx + 0.5) * factor - 0.5,
        cy=(intrinsics.cy + 0.5) * factor - 0.5,
    )


@functools.lru_cache(maxsize=4)
def _background(world: SimWorld) -> np.ndarray:
    """The static scene behind the board (H,W,3) float: the table top ray-traced as a plane
    (a grain texture on it), the floor below it, a wall far behind; fixed per world (seen
    through the camera's true intrinsics)."""
    K = world.true_intrinsics
    rng = np.random.default_rng([world.seed, 2207])
    dirs = K.ray_directions().reshape(-1, 3) @ world.base_T_camera[:3, :3].T
    origin = world.camera_position
    table = world.table
    H, W = K.height, K.width
    out = np.empty((H * W, 3))
    wall = np.array([196.0, 198.0, 202.0])
    out[:] = wall
    filled = np.zeros(H * W, dtype=bool)
    dz = dirs[:, 2]
    light = np.asarray(world.lighting.light_direction, dtype=float)
    light /= np.linalg.norm(light)
    up_shade = world.lighting.ambient + (1.0 - world.lighting.ambient) * max(light[2], 0.0)
    for height, colour, is_table in (
        (table.top_z_m, np.asarray(table.color_rgb, float), True),
        (table.top_z_m - 0.75, np.array([92.0, 96.0, 104.0]), False),
    ):
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height - origin[2]) / dz
        hit = (s > 0) & np.isfinite(s)
        points = origin + dirs * np.where(hit, s, 0.0)[:, None]
        if is_table:
            hit &= (points[:, 0] >= table.x_range_m[0]) & (points[:, 0] <= table.x_range_m[1])
            hit &= (points[:, 1] >= table.y_range_m[0]) & (points[:, 1] <= table.y_range_m[1])
        # wood-like grain: stripes along x with a slow random phase
        grain = 1.0 + (0.06 if is_table else 0.0) * np.sin(
            points[:, 1] * 90.0 + 3.0 * np.sin(points[:, 0] * 7.0)
        )
        free = hit & ~filled
        out[free] = colour * up_shade * grain[free, None]
        filled |= free
    noise = rng.normal(0.0, 1.0, size=(H // 16 + 2, W // 16 + 2))
    import cv2

    smooth = cv2.resize(noise, (W, H), interpolation=cv2.INTER_CUBIC).reshape(-1, 1)
    out *= 1.0 + 0.04 * smooth
    out = out.reshape(H, W, 3).astype(np.float32)
    out.setflags(write=False)
    return out


def _texture_scale(f_px: float, depth_m: float) -> float:
    """A power-of-two texture resolution [px/m] at or above the projected one."""
    projected = f_px / max(depth_m, 1e-3)
    return float(np.clip(2.0 ** math.ceil(math.log2(projected)), 512.0, 16384.0))


def render_board_image(
    world: SimWorld,
    q: np.ndarray | None,
    board,
    rng: np.random.Generator,
    *,
    base_T_tool: np.ndarray | None = None,
) -> tuple[np.ndarray, CameraIntrinsics]:
    """The colour image (H,W,3) uint8 RGB of the tripod camera with the arm's encoders at
    ``q`` [rad] (or the tool truly at ``base_T_tool``, see :func:`board_view`), the board
    drawn at its TRUE pose through the camera's TRUE intrinsics, and the camera's NOMINAL
    intrinsics (what it reports).

    The printed face shows only when it faces the camera (else the plate's grey back);
    nothing is drawn when the plate reaches behind the camera. Lighting, blur and noise are
    drawn from ``world.lighting`` (plus the lab's extra blur and noise) with ``rng``.
    """
    import cv2

    K = world.true_intrinsics
    camera_T_board = board_view(world, q, board, base_T_tool=base_T_tool)
    background = _background(world)
    H, W = K.height, K.width
    image = background.copy()
    plate_w, plate_h = board.plate_size_m
    m = board.margin_m
    plate = np.array(
        [
            [-m, -m, 0.0],
            [plate_w - m, -m, 0.0],
            [plate_w - m, plate_h - m, 0.0],
            [-m, plate_h - m, 0.0],
        ]
    )
    plate_cam = transform_points(camera_T_board, plate)
    if np.all(plate_cam[:, 2] > 0.05):
        Kss = _scaled(K, SUPERSAMPLE)
        centre_depth = float(transform_points(camera_T_board, board.centre_board[None])[0, 2])
        R, t = camera_T_board[:3, :3], camera_T_board[:3, 3]
        front = float(R[:, 2] @ t) > 0.0  # the printed face (seen from -z) faces the camera
        if front:
            texture, scale, origin_px = board.texture(_texture_scale(Kss.fx, centre_depth))
        else:
            scale = _texture_scale(Kss.fx, centre_depth) / 4.0
            size = (max(2, round(plate_h * scale)), max(2, round(plate_w * scale)))
            texture = np.full(size, 70, np.uint8)
            scale = size[1] / plate_w
            origin_px = m * scale - 0.5
        # texture pixel (u, v) shows board point ((u - origin_px) / scale, (v - ...) / scale, 0)
        shift = -origin_px / scale
        A = np.array([[1.0 / scale, 0.0, shift], [0.0, 1.0 / scale, shift], [0.0, 0.0, 1.0]])
        Hmat = Kss.matrix @ np.column_stack([R[:, 0], R[:, 1], t]) @ A
        size_ss = (Kss.width, Kss.height)
        warped = cv2.warpPerspective(
            texture, Hmat, size_ss, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
        )
        alpha = cv2.warpPerspective(
            np.full(texture.shape, 255, np.uint8),
            Hmat,
            size_ss,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
        )
        warped = cv2.resize(warped, (W, H), interpolation=cv2.INTER_AREA).astype(np.float32)
        alpha = cv2.resize(alpha, (W, H), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        light = np.asarray(world.lighting.light_direction, dtype=float)
        light /= np.linalg.norm(light)
        normal_base = -(world.base_T_camera[:3, :3] @ R[:, 2]) * (1.0 if front else -1.0)
        shade = world.lighting.ambient + (1.0 - world.lighting.ambient) * max(
            0.0, float(normal_base @ light)
        )
        board_rgb = (warped * np.float32(shade))[..., None] * np.array([1.0, 1.0, 0.98], np.float32)
        image = alpha[..., None] * board_rgb + (1.0 - alpha[..., None]) * image
    return _camera_response(image, _lab_lighting(world), rng), world.intrinsics


def _lab_lighting(world: SimWorld) -> Lighting:
    """The world's lighting with the lab's extra blur and read noise added (in quadrature:
    two Gaussian blurs, two independent noises); the world's own without them."""
    blur, noise = world.lab.board_blur_px, world.lab.board_noise_dn
    if blur == 0.0 and noise == 0.0:
        return world.lighting
    lighting = world.lighting
    lo, hi = lighting.blur_sigma_px
    return replace(
        lighting,
        blur_sigma_px=(math.hypot(lo, blur), math.hypot(hi, blur)),
        read_noise_dn=math.hypot(lighting.read_noise_dn, noise),
    )


def _camera_response(image: np.ndarray, lighting: Lighting, rng: np.random.Generator) -> np.ndarray:
    """Blur, exposure (gain, offset, gradient) and sensor noise on a linear image [DN]."""
    import cv2

    H, W = image.shape[:2]
    sigma = rng.uniform(*lighting.blur_sigma_px)
    if sigma > 0.05:
        image = cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, sigmaY=sigma)
    gain = rng.uniform(*lighting.gain_range)
    offset = rng.uniform(*lighting.offset_range)
    amplitude = rng.uniform(0.0, lighting.gradient_max) if lighting.gradient_max > 0 else 0.0
    phi = rng.uniform(0.0, 2.0 * math.pi)
    xs = ((np.arange(W, dtype=np.float32) - W / 2.0) / W * 2.0 * math.cos(phi))[None, :]
    ys = ((np.arange(H, dtype=np.float32) - H / 2.0) / H * 2.0 * math.sin(phi))[:, None]
    factor = np.float32(gain) * (1.0 + np.float32(amplitude) * (xs + ys))
    image = image.astype(np.float32) * factor[..., None] + np.float32(offset)
    if lighting.read_noise_dn > 0 or lighting.shot_noise_gain > 0:
        variance = lighting.read_noise_dn**2 + lighting.shot_noise_gain * np.clip(image, 0, None)
        image += rng.standard_normal(size=image.shape, dtype=np.float32) * np.sqrt(variance)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)
