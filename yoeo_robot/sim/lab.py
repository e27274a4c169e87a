"""A lab's errors: what a real arm and camera get wrong that the simulated world gets right.

The simulated world is exact where a lab is not: forward kinematics of the encoder readings
are the arm's true geometry and the camera's intrinsics are known, so hand-eye calibration
in simulation comes out at a fraction of a millimetre. :class:`LabErrorSpec` (the run
config's ``sim.lab``) gives the spread of each error a lab has; :func:`draw_lab_errors`
draws one lab's values (:class:`LabErrors`) from a world seed; the world then renders with
the TRUE values while the pipeline, the planner and the calibration keep the NOMINAL ones:

- **Encoder zero offsets**: joint ``i`` reports ``q_i`` while its link is turned by
  ``q_i + encoder_offset_rad[i]``.
- **Link lengths**: every joint origin of the arm's URDF (``joint_1`` .. ``joint_6`` and
  the tool frame) that has a length is longer by ``link_length_delta_m`` along its own
  direction (an origin without a length, joint 1's, stays where it is).
- **Camera intrinsics**: the colour camera's true focal lengths and principal point differ
  from the nominal (reported) ones; the depth image is aligned to the colour camera, so its
  true intrinsics carry the same relative errors. Depth readings are scaled by
  ``depth_scale`` (a scale bias).
- **Board images**: extra blur and read noise on top of the world's lighting model.
- **Object physics**: mass, surface friction, joint damping and joint stiction (dry
  friction) of the objects scaled by drawn factors (:meth:`LabErrors.object_physics`).

:func:`true_tool_pose` is the erroneous arm's true ``base_T_tool`` for the kinematic sim;
the physics world builds the same chain into its MJCF
(:func:`~yoeo_robot.sim.physics.mjcf.build_mjcf` with ``lab=``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from pydantic import ConfigDict, Field

from yoeo_robot.camera import DEFAULT_INTRINSICS, CameraIntrinsics, aligned_depth_intrinsics
from yoeo_robot.config.loader import StrictModel
from yoeo_robot.geometry import make_T, rotation_about

__all__ = [
    "N_ORIGINS",
    "LabErrorSpec",
    "LabErrors",
    "chain_tool_pose",
    "draw_lab_errors",
    "perturbed_origin",
    "true_tool_pose",
]

N_ORIGINS = 7
"""Joint origins with a link length: ``joint_1`` .. ``joint_6`` and the tool frame."""

_RNG_TAG = 5519
"""The lab's own rng stream ``default_rng([seed, _RNG_TAG])``: the world's other draws from
the same seed do not change when lab errors are switched on."""


class LabErrorSpec(StrictModel):
    """The spread of each error of a lab (``sim.lab``); every one may be set to zero.

    Defaults are a plausible lab; :meth:`zero` is the exact simulated world.
    """

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=True)

    encoder_offset_deg: float = Field(
        0.2,
        ge=0.0,
        description="sigma of each joint's encoder zero offset [deg] (a Kinova Gen2's zero "
        "after a reference reset is good to a few tenths of a degree)",
    )
    link_length_mm: float = Field(
        1.0,
        ge=0.0,
        description="sigma of each link offset's length error [mm] (machining and assembly "
        "of tubes and actuator flanges)",
    )
    focal_percent: float = Field(
        0.5,
        ge=0.0,
        description="sigma of the colour camera's fx and fy error [%] (factory intrinsics of a "
        "RealSense colour stream are good to about half a percent)",
    )
    principal_point_px: float = Field(
        2.0,
        ge=0.0,
        description="sigma of the principal point's error, per axis [px] (factory "
        "calibration, 1280x720)",
    )
    depth_scale_percent: float = Field(
        0.5,
        ge=0.0,
        description="sigma of the depth scale bias [%] (a D435's depth is within about 1-2 % "
        "at 1-2 m; half of it is a scale bias)",
    )
    board_blur_px: float = Field(
        0.5,
        ge=0.0,
        description="extra Gaussian blur of the board images, drawn uniformly up to this "
        "[px] per world (focus of a fixed-focus lens), on top of the lighting's",
    )
    board_noise_dn: float = Field(
        2.0,
        ge=0.0,
        description="extra read noise of the board images, drawn uniformly up to this [DN] "
        "per world (a darker lab, higher gain), on top of the lighting's",
    )
    object_mass_percent: float = Field(
        20.0,
        ge=0.0,
        lt=100.0,
        description="object mass factor uniform in 1 +- this [%] (MDF and wood densities "
        "500-750 kg/m^3 around the 650 of ObjectPhysics)",
    )
    friction_percent: float = Field(
        25.0,
        ge=0.0,
        lt=100.0,
        description="object surface friction factor uniform in 1 +- this [%] (sliding "
        "0.45-0.75 around ObjectPhysics' 0.6: lacquered wood to bare MDF)",
    )
    joint_damping_percent: float = Field(
        50.0,
        ge=0.0,
        lt=100.0,
        description="object joint damping factor uniform in 1 +- this [%] (runners and "
        "hinges vary by a factor of about 2 between pieces of furniture)",
    )
    joint_stiction_percent: float = Field(
        50.0,
        ge=0.0,
        lt=100.0,
        description="object joint dry friction (stiction) factor uniform in 1 +- this [%] "
        "(as the damping)",
    )

    @classmethod
    def zero(cls) -> LabErrorSpec:
        """No errors at all: the exact simulated world."""
        return cls(**{name: 0.0 for name in cls.model_fields})


def _zeros6() -> np.ndarray:
    return np.zeros(6)


def _zeros_origins() -> np.ndarray:
    return np.zeros(N_ORIGINS)


@dataclass(frozen=True, eq=False)
class LabErrors:
    """The errors drawn for one world (:func:`draw_lab_errors`); :meth:`none` is exact.

    Attributes:
        encoder_offset_rad: (6,) the link turns by ``q + offset`` when the joint reports
            ``q`` [rad].
        link_length_delta_m: (7,) extra length of each joint origin along its direction
            (``joint_1`` .. ``joint_6``, then the tool frame) [m]; an origin without a
            length (joint 1's in Kinova's URDFs) ignores its entry, and
            :func:`draw_lab_errors` draws 0 for it.
        focal_error: (2,) relative error of the true fx, fy against the nominal ones.
        principal_point_error_px: (2,) true minus nominal cx, cy of the colour camera [px].
        color_intrinsics: the colour camera's TRUE intrinsics (None: the nominal ones).
        depth_intrinsics: the aligned depth image's TRUE intrinsics (None: the nominal).
        depth_scale: reported depth = ``depth_scale`` x the sensor's noisy depth.
        board_blur_px: extra blur sigma of the board images [px].
        board_noise_dn: extra read noise of the board images [DN].
        object_mass_factor, friction_factor, joint_damping_factor, joint_stiction_factor:
            factors on the objects' densities, surface friction, joint damping and joint
            dry friction (:meth:`object_physics`).
        seed: the world seed they were drawn from (None for :meth:`none`).
    """

    encoder_offset_rad: np.ndarray = field(default_factory=_zeros6)
    link_length_delta_m: np.ndarray = field(default_factory=_zeros_origins)
    focal_error: np.ndarray = field(default_factory=lambda: np.zeros(2))
    principal_point_error_px: np.ndarray = field(default_factory=lambda: np.zeros(2))
    color_intrinsics: CameraIntrinsics | None = None
    depth_intrinsics: CameraIntrinsics | None = None
    depth_scale: float = 1.0
    board_blur_px: float = 0.0
    board_noise_dn: float = 0.0
    object_mass_factor: float = 1.0
    friction_factor: float = 1.0
    joint_damping_factor: float = 1.0
    joint_stiction_factor: float = 1.0
    seed: int | None = None

    def __post_init__(self) -> None:
        offsets = np.asarray(self.encoder_offset_rad, dtype=float).reshape(6)
        deltas = np.asarray(self.link_length_delta_m, dtype=float).reshape(N_ORIGINS)
        for name, value in (("encoder_offset_rad", offsets), ("link_length_delta_m", deltas)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def none(cls) -> LabErrors:
        """The exact world: no error anywhere."""
        return cls()

    @property
    def has_kinematic_errors(self) -> bool:
        """Whether the arm's true geometry differs from the robot model's."""
        return bool(np.any(self.encoder_offset_rad) or np.any(self.link_length_delta_m))

    @property
    def is_none(self) -> bool:
        """Whether nothing differs from the exact world."""
        return (
            not self.has_kinematic_errors
            and self.color_intrinsics is None
            and self.depth_intrinsics is None
            and self.depth_scale == 1.0
            and self.board_blur_px == 0.0
            and self.board_noise_dn == 0.0
            and self.object_mass_factor == 1.0
            and self.friction_factor == 1.0
            and self.joint_damping_factor == 1.0
            and self.joint_stiction_factor == 1.0
        )

    def object_physics(self, base):
        """``base`` (an :class:`~yoeo_robot.sim.physics.config.ObjectPhysics`) with this
        lab's mass, friction, damping and stiction factors applied."""
        f = self.friction_factor
        return replace(
            base,
            density_kg_m3=base.density_kg_m3 * self.object_mass_factor,
            fixture_density_kg_m3=base.fixture_density_kg_m3 * self.object_mass_factor,
            friction=(base.friction[0] * f, base.friction[1] * f, base.friction[2] * f),
            prismatic_damping=base.prismatic_damping * self.joint_damping_factor,
            revolute_damping=base.revolute_damping * self.joint_damping_factor,
            prismatic_frictionloss=base.prismatic_frictionloss * self.joint_stiction_factor,
            revolute_frictionloss=base.revolute_frictionloss * self.joint_stiction_factor,
        )

    def describe(self) -> dict:
        """Plain JSON values for the run record (degrees, mm, %, px, DN)."""
        return {
            "encoder_offset_deg": np.round(np.degrees(self.encoder_offset_rad), 5).tolist(),
            "link_length_delta_mm": np.round(self.link_length_delta_m * 1e3, 4).tolist(),
            "focal_error_percent": np.round(self.focal_error * 100.0, 4).tolist(),
            "principal_point_error_px": np.round(self.principal_point_error_px, 4).tolist(),
            "depth_scale_error_percent": round((self.depth_scale - 1.0) * 100.0, 4),
            "board_extra_blur_px": round(self.board_blur_px, 4),
            "board_extra_noise_dn": round(self.board_noise_dn, 4),
            "object_mass_percent": round((self.object_mass_factor - 1.0) * 100.0, 3),
            "friction_percent": round((self.friction_factor - 1.0) * 100.0, 3),
            "joint_damping_percent": round((self.joint_damping_factor - 1.0) * 100.0, 3),
            "joint_stiction_percent": round((self.joint_stiction_factor - 1.0) * 100.0, 3),
            "seed": self.seed,
        }


def _true_intrinsics(
    nominal: CameraIntrinsics, focal_error: np.ndarray, shift_px: np.ndarray
) -> CameraIntrinsics:
    return CameraIntrinsics(
        width=nominal.width,
        height=nominal.height,
        fx=nominal.fx * (1.0 + float(focal_error[0])),
        fy=nominal.fy * (1.0 + float(focal_error[1])),
        cx=float(nominal.cx) + float(shift_px[0]),
        cy=float(nominal.cy) + float(shift_px[1]),
    )


def draw_lab_errors(
    spec: LabErrorSpec,
    seed: int,
    *,
    intrinsics: CameraIntrinsics | None = None,
    depth_intrinsics: CameraIntrinsics | None = None,
) -> LabErrors:
    """One lab's errors drawn from ``spec`` with the world seed ``seed`` (deterministic; its
    own rng stream, so the world's other draws do not change).

    ``intrinsics`` / ``depth_intrinsics`` are the NOMINAL colour and aligned depth cameras
    the true ones are derived from (default: :func:`~yoeo_robot.sim.world.default_world`'s).
    Encoder offsets, link lengths, focal, principal point and depth scale errors are
    Gaussian with the spec's sigmas; blur and noise uniform up to the spec's; the object
    factors uniform in 1 +- the spec's percentages. Every value is drawn whatever the spec
    says (a zero spread gives a zero error), so one error's spread never changes another's
    draw.
    """
    if intrinsics is None or depth_intrinsics is None:
        intrinsics = intrinsics or DEFAULT_INTRINSICS
        depth_intrinsics = depth_intrinsics or aligned_depth_intrinsics(intrinsics)
    rng = np.random.default_rng([int(seed), _RNG_TAG])
    offsets = rng.normal(0.0, math.radians(spec.encoder_offset_deg), size=6)
    lengths = rng.normal(0.0, spec.link_length_mm * 1e-3, size=N_ORIGINS)
    lengths[0] = 0.0  # joint 1's origin is the base flange itself: no length to be wrong
    focal = rng.normal(0.0, spec.focal_percent / 100.0, size=2)
    shift = rng.normal(0.0, spec.principal_point_px, size=2)
    depth_scale = 1.0 + rng.normal(0.0, spec.depth_scale_percent / 100.0)
    blur = rng.uniform(0.0, 1.0) * spec.board_blur_px
    noise = rng.uniform(0.0, 1.0) * spec.board_noise_dn
    factors = (
        1.0
        + rng.uniform(-1.0, 1.0, size=4)
        * np.array(
            [
                spec.object_mass_percent,
                spec.friction_percent,
                spec.joint_damping_percent,
                spec.joint_stiction_percent,
            ]
        )
        / 100.0
    )
    cameras_exact = not (np.any(focal) or np.any(shift))
    # the depth image is aligned to the colour camera: the same relative errors, the
    # principal point's shift at its resolution
    depth_shift = shift * (depth_intrinsics.width / intrinsics.width)
    return LabErrors(
        encoder_offset_rad=offsets,
        link_length_delta_m=lengths,
        focal_error=focal,
        principal_point_error_px=shift,
        color_intrinsics=None if cameras_exact else _true_intrinsics(intrinsics, focal, shift),
        depth_intrinsics=None
        if cameras_exact
        else _true_intrinsics(depth_intrinsics, focal, depth_shift),
        depth_scale=float(depth_scale),
        board_blur_px=float(blur),
        board_noise_dn=float(noise),
        object_mass_factor=float(factors[0]),
        friction_factor=float(factors[1]),
        joint_damping_factor=float(factors[2]),
        joint_stiction_factor=float(factors[3]),
        seed=int(seed),
    )


# ---------------------------------------------------------------------------- kinematics


def perturbed_origin(
    parent_T_origin: np.ndarray, index: int, axis: np.ndarray | None, lab: LabErrors
) -> np.ndarray:
    """A URDF joint origin (4,4) of the erroneous arm: longer by
    ``lab.link_length_delta_m[index]`` along its own translation (an origin without one
    stays), and for an arm joint (``axis`` given) turned by its encoder offset about the
    joint axis, so the link sits at ``q + offset`` when the joint reports ``q``.

    ``index``: 0-5 for ``joint_1`` .. ``joint_6``, 6 for the tool frame (no axis).
    """
    T = np.array(parent_T_origin, dtype=float)
    delta = float(lab.link_length_delta_m[index])
    length = float(np.linalg.norm(T[:3, 3]))
    if delta != 0.0 and length > 1e-9:
        T[:3, 3] *= 1.0 + delta / length
    if axis is not None:
        offset = float(lab.encoder_offset_rad[index])
        if offset != 0.0:
            T = T @ make_T(rotation_about(np.asarray(axis, dtype=float), offset), None)
    return T


@functools.lru_cache(maxsize=4)
def urdf_origin(element) -> np.ndarray:
    """``parent_T_origin`` (4,4) of a URDF ``<origin>`` element (identity for None)."""
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    if element is None:
        return T
    xyz = [float(v) for v in element.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in element.get("rpy", "0 0 0").split()]
    # URDF rpy is fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


def _chain(robot: str) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...], np.ndarray]:
    """The URDF's joint origins (``parent_T_origin`` of joint_1..joint_6), their axes, and
    the tool frame's origin in link 6, as the MJCF reads them."""
    import xml.etree.ElementTree as ET

    from yoeo_robot.planning.urdf_gen import JOINT_NAMES, TOOL_LINK, urdf_dir

    root = ET.fromstring((urdf_dir() / f"{robot}.urdf").read_text(encoding="utf-8"))
    joints = {j.get("name"): j for j in root.findall("joint")}
    origins, axes = [], []
    for name in JOINT_NAMES:
        joint = joints[name]
        origins.append(urdf_origin(joint.find("origin")))
        axes.append(np.array([float(v) for v in joint.find("axis").get("xyz").split()]))
    (tool,) = [j for j in joints.values() if j.find("child").get("link") == TOOL_LINK]
    return tuple(origins), tuple(axes), urdf_origin(tool.find("origin"))


def chain_tool_pose(robot: str, q: np.ndarray, lab: LabErrors) -> np.ndarray:
    """``base_T_tool`` (4,4) of the URDF chain with ``lab``'s kinematic errors at encoder
    readings ``q`` (6,) [rad] (with no errors: the robot model's FK)."""
    origins, axes, tool = _chain(robot)
    q = np.asarray(q, dtype=float).reshape(6)
    T = np.eye(4)
    for i, (origin, axis) in enumerate(zip(origins, axes, strict=True)):
        T = T @ perturbed_origin(origin, i, axis, lab) @ make_T(rotation_about(axis, q[i]), None)
    return T @ perturbed_origin(tool, 6, None, lab)


def true_tool_pose(robot: str, q: np.ndarray, lab: LabErrors) -> np.ndarray:
    """The TRUE ``base_T_tool`` (4,4) of the arm ``robot`` with ``lab``'s errors when its
    encoders read ``q`` (6,) [rad]: the robot model's FK when the lab has no kinematic
    errors (bit for bit what the planner computes), else :func:`chain_tool_pose`."""
    if not lab.has_kinematic_errors:
        return _model(robot).fk(np.asarray(q, dtype=float))
    return chain_tool_pose(robot, q, lab)


@functools.lru_cache(maxsize=4)
def _model(name: str):
    from yoeo_robot.planning.robot import load_robot

    return load_robot(name)
