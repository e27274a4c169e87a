"""Refine the arm's encoder zero offsets (and link lengths) with the camera pose.

The hand-eye solve (:mod:`yoeo_robot.calibration.solve`) trusts the robot model's forward
kinematics of the encoder readings. A real arm's encoders read zero a few tenths of a degree
off (a Gen2 after a reference reset; the simulated lab draws 0.2 deg per joint) and its links
are machined to a millimetre or so, which puts the camera millimetres off (docs/physics.md,
"A lab's errors"). :func:`refine_joint_offsets` starts from the hand-eye solution and solves,
by nonlinear least squares (``scipy.optimize.least_squares``), ``base_T_camera`` (6),
``tool_T_board`` (6), the zero offsets of joints 2-5 and the lengths of the links ending at
joints 3-6 together, minimising the reprojection error of every detected board corner in
every view: corner ``p`` of view ``i`` is predicted at ``project(K, inv(base_T_camera)
FK_L(q_i + offset) tool_T_board p)``, FK_L the robot model's with each refined joint
origin longer by its length error along its own direction, through the intrinsics the
calibration uses (solved or nominal), held fixed.

What the views cannot tell apart is left out. Joint 1's axis is the base z axis through the
base origin: the arm turned by its offset is the camera turned the other way about that
axis, exactly; and joint 2's origin (the shoulder height) runs along that axis, so its
length is the camera's height. Joint 6's offset turns the board about the last axis and the
tool frame's length runs along it: the board mount absorbs both. Those errors stay in the
camera pose and the mount, where they are harmless to a planner that uses the same robot
model (the camera is then where the model's base frame sees it). The link lengths are
refined with the offsets because the offsets alone soak up their errors: measured in the
physics world (seeds 0-3), offsets alone came out up to 0.2 deg wrong and moved the camera
further from the truth; with the lengths both were recovered (docs/physics.md).

Each refined offset and length is regularised toward 0 with a Gaussian prior
(:data:`PRIOR_SD_DEG`, :data:`LENGTH_PRIOR_SD_MM`: a lab's spread), and the corners'
residuals pass a robust (soft L1) loss scaled by their fitted noise, so a few bad corners
do not pull the solution. The standard errors come from the Gauss-Newton covariance at the
solution, prior included; they treat the corners' errors as independent.

The refinement is refused, and the plain hand-eye kept with the reason, below
:data:`MIN_VIEWS` views, when the views do not determine the unknowns (an information
matrix of condition number above :data:`MAX_CONDITION`) or the views alone leave an offset
or a length more uncertain than its prior, when the solve does not converge, when an offset
or a length comes out beyond :data:`MAX_OFFSET_DEG` / :data:`MAX_LENGTH_MM`, or when the
corners' reprojection RMS is not lower than the hand-eye's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from yoeo_robot.calibration.board import Board
from yoeo_robot.calibration.detect import BoardDetection
from yoeo_robot.calibration.result import SolvedJointOffsets
from yoeo_robot.calibration.solve import pose_error
from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import InputError
from yoeo_robot.geometry import invert, make_T

__all__ = [
    "DEFAULT_JOINT_OFFSETS_MODE",
    "JOINT_OFFSETS_MODES",
    "LENGTH_PRIOR_SD_MM",
    "MAX_CONDITION",
    "MAX_LENGTH_MM",
    "MAX_OFFSET_DEG",
    "MIN_VIEWS",
    "PRIOR_SD_DEG",
    "REFINED_JOINTS",
    "REFINED_LENGTHS",
    "JointOffsetRefinement",
    "KinematicChain",
    "off_joint_offsets",
    "refine_joint_offsets",
    "reprojection_residuals_px",
]

JOINT_OFFSETS_MODES = ("solve", "off")
"""``calibrate --joint-offsets``: refine them with the camera pose, or keep the hand-eye."""
DEFAULT_JOINT_OFFSETS_MODE = "solve"
"""Chosen by measurement (docs/physics.md, "Calibration in the physics world"): in the
physics world with a lab's errors, seeds 0-9, 18 views, it takes the median error against
the true camera pose from 5.8 mm / 0.27 deg to 3.0 mm / 0.16 deg (in the robot model's base
frame, joint 1's zero and the shoulder height moved into the truth: 4.5 mm / 0.21 deg to
0.65 mm / 0.022 deg); in the exact kinematic world from 0.17 mm / 0.016 deg to 0.06 mm /
0.004 deg (bundle adjustment of every corner beats the hand-eye on PnP poses)."""
REFINED_JOINTS = (2, 3, 4, 5)
"""The joints (1-based) whose zero is refined; 1 and 6 are confounded with the camera's yaw
about the base z axis and with the board's mount (module docstring)."""
REFINED_LENGTHS = (3, 4, 5, 6)
"""The joints (1-based) whose URDF origin's length is refined: joint k's origin is the link
from joint k-1 to joint k (upper arm, elbow offset, forearm, wrist link). Joint 2's runs
along the base z axis (the camera's height) and the tool frame's along the last axis (the
mount's)."""
PRIOR_SD_DEG = 0.2
"""The spread the offsets are regularised toward 0 with [deg]: a Gen2's zero after a
reference reset is good to a few tenths of a degree (the simulated lab's default sigma)."""
LENGTH_PRIOR_SD_MM = 1.0
"""The spread the link length errors are regularised toward 0 with [mm] (machining and
assembly; the simulated lab's default sigma)."""
MIN_VIEWS = 10
"""Fewest board views for a refinement (the same floor as the intrinsics solve's)."""
MAX_CONDITION = 1e10
"""Refuse when the views' information matrix on the unknowns (scaled to 1 mrad, 1 mm) is
this close to singular: some combination of camera, mount, offsets and lengths is not
determined. The 18 default poses give about 2e4."""
MAX_OFFSET_DEG = 2.0
"""Largest believable offset [deg] (ten times the prior's spread): beyond it the solve is
bad, not the arm."""
MAX_LENGTH_MM = 10.0
"""Largest believable link length error [mm] (ten times the prior's spread)."""

_N_POSE = 12  # base_T_camera (6) and tool_T_board (6) perturbations
_ROBUST_SCALE = 3.0
"""Corners off by more than this many of their noise sigmas count less (soft L1)."""


@dataclass(frozen=True)
class JointOffsetRefinement:
    """What :func:`refine_joint_offsets` gives: the record of the offsets and lengths (or of
    the refusal), and the camera pose and board mount that go with them (the given
    hand-eye ones when refused)."""

    offsets: SolvedJointOffsets
    base_T_camera: np.ndarray
    tool_T_board: np.ndarray


def off_joint_offsets(note: str = "--joint-offsets off") -> SolvedJointOffsets:
    """The record of a calibration that did not refine the offsets."""
    return SolvedJointOffsets(source="off", note=note)


class KinematicChain:
    """The robot model's forward kinematics with joint zero offsets and joint origin length
    errors: the link of joint k turns by ``q_k + offset_k``, and joint k's origin lies
    ``length_delta_m[k-1]`` further along its own direction (an origin without a length,
    joint 1's, stays). Works on its own copy of the Pinocchio model (the robot model's is
    never changed).

    ``robot``: a :class:`~yoeo_robot.planning.robot.RobotModel`.
    """

    def __init__(self, robot) -> None:
        self.robot = robot
        self.model = robot.model.copy()
        self.data = self.model.createData()
        self._ids = [self.model.getJointId(name) for name in robot.joint_names]
        self._nominal = [self.model.jointPlacements[j].translation.copy() for j in self._ids]
        self._lengths = np.zeros(len(self._ids))

    @property
    def n_joints(self) -> int:
        return len(self._ids)

    def origin_length_m(self, joint: int) -> float:
        """The nominal length of joint ``joint``'s (1-based) URDF origin [m]."""
        return float(np.linalg.norm(self._nominal[joint - 1]))

    def set_lengths(self, length_delta_m: np.ndarray) -> None:
        """Make every joint origin longer by ``length_delta_m`` (n_joints,) [m]."""
        deltas = np.asarray(length_delta_m, dtype=float).reshape(self.n_joints)
        if np.array_equal(deltas, self._lengths):
            return
        for j, t, delta in zip(self._ids, self._nominal, deltas, strict=True):
            length = float(np.linalg.norm(t))
            if length > 1e-9:
                self.model.jointPlacements[j].translation = t * (1.0 + delta / length)
        self._lengths = deltas.copy()

    def fk(self, q: np.ndarray, offsets_rad: np.ndarray | None = None) -> np.ndarray:
        """``base_T_tool`` (4,4) at encoder readings ``q`` [rad] plus ``offsets_rad``."""
        import pinocchio as pin

        q = np.asarray(q, dtype=float)
        if offsets_rad is not None:
            q = q + offsets_rad
        pin.forwardKinematics(self.model, self.data, self.robot.to_pin(q))
        frame = pin.updateFramePlacement(self.model, self.data, self.robot.tool_frame_id)
        return frame.homogeneous


def _perturbed(T: np.ndarray, x6: np.ndarray) -> np.ndarray:
    """``T`` times a small motion: rotation vector ``x6[:3]`` [rad], translation
    ``x6[3:]`` [m], both in ``T``'s own frame."""
    import cv2

    return T @ make_T(cv2.Rodrigues(np.asarray(x6[:3], dtype=float))[0], x6[3:])


@dataclass(frozen=True)
class _Views:
    q_rad: np.ndarray  # (V, n_joints)
    points: tuple[np.ndarray, ...]  # board-frame corners per view (N_i, 3) [m]
    pixels: np.ndarray  # all detected corners, stacked (N, 2) [px]


def _views(
    q_rad: Sequence[np.ndarray], detections: Sequence[BoardDetection], board: Board
) -> _Views:
    if len(q_rad) != len(detections):
        raise ValueError(f"{len(q_rad)} joint readings but {len(detections)} board views")
    if any(not d.ok for d in detections):
        raise InputError("the joint offset refinement takes usable views only", key="views")
    corners = board.corners_board()
    return _Views(
        q_rad=np.array([np.asarray(q, dtype=float).ravel() for q in q_rad]),
        points=tuple(corners[d.ids] for d in detections),
        pixels=np.concatenate([np.asarray(d.corners_px, dtype=float) for d in detections]),
    )


def _project(K: np.ndarray, dist: np.ndarray | None, points_camera: np.ndarray) -> np.ndarray:
    if dist is None or not np.any(dist):
        uv = points_camera[:, :2] / points_camera[:, 2:3]
        return uv * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])
    import cv2

    projected, _ = cv2.projectPoints(
        points_camera.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, np.asarray(dist, float)
    )
    return projected.reshape(-1, 2)


def _predicted_px(
    views: _Views,
    chain: KinematicChain,
    K: np.ndarray,
    dist: np.ndarray | None,
    base_T_camera: np.ndarray,
    tool_T_board: np.ndarray,
    offsets_rad: np.ndarray,
    length_delta_m: np.ndarray,
) -> np.ndarray:
    camera_T_base = invert(base_T_camera)
    chain.set_lengths(length_delta_m)
    stacked = []
    for q, points in zip(views.q_rad, views.points, strict=True):
        camera_T_board = camera_T_base @ chain.fk(q, offsets_rad) @ tool_T_board
        stacked.append(points @ camera_T_board[:3, :3].T + camera_T_board[:3, 3])
    return _project(K, dist, np.concatenate(stacked))


def reprojection_residuals_px(
    q_rad: Sequence[np.ndarray],
    detections: Sequence[BoardDetection],
    board: Board,
    intrinsics: CameraIntrinsics,
    dist_coeffs: np.ndarray | None,
    robot,
    base_T_camera: np.ndarray,
    tool_T_board: np.ndarray,
    offsets_rad: np.ndarray | None = None,
    length_delta_m: np.ndarray | None = None,
) -> np.ndarray:
    """Distance of every detected corner to its prediction through the camera pose, the
    board mount and the robot model's FK at the readings ``q_rad`` plus ``offsets_rad``
    (n_joints,) [rad], with the joint origins longer by ``length_delta_m`` (n_joints,) [m]
    (default: neither), stacked over the views (N,) [px]."""
    views = _views(q_rad, detections, board)
    chain = KinematicChain(robot)
    zeros = np.zeros(chain.n_joints)
    predicted = _predicted_px(
        views,
        chain,
        intrinsics.matrix,
        dist_coeffs,
        base_T_camera,
        tool_T_board,
        zeros if offsets_rad is None else np.asarray(offsets_rad, dtype=float),
        zeros if length_delta_m is None else np.asarray(length_delta_m, dtype=float),
    )
    return np.linalg.norm(predicted - views.pixels, axis=1)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def _joint_list(values: Sequence[int], n_joints: int, what: str) -> tuple[int, ...]:
    out = tuple(int(j) for j in values)
    if any(j < 1 or j > n_joints for j in out) or len(set(out)) != len(out):
        raise InputError(
            f"{what} must be distinct joint numbers in 1..{n_joints}, got {list(out)}",
            key="joints",
        )
    return out


def _soft_l1_on_first(n: int):
    """A ``least_squares`` loss: soft L1 on the first ``n`` residuals (the corners', in
    units of their noise), plain squares on the rest (the priors)."""
    c2 = _ROBUST_SCALE**2

    def loss(z: np.ndarray) -> np.ndarray:
        rho = np.empty((3, len(z)))
        rho[0], rho[1], rho[2] = z, 1.0, 0.0
        t = 1.0 + z[:n] / c2
        rho[0, :n] = 2.0 * c2 * (np.sqrt(t) - 1.0)
        rho[1, :n] = 1.0 / np.sqrt(t)
        rho[2, :n] = -0.5 / (c2 * t**1.5)
        return rho

    return loss


def refine_joint_offsets(
    q_rad: Sequence[np.ndarray],
    detections: Sequence[BoardDetection],
    board: Board,
    intrinsics: CameraIntrinsics,
    dist_coeffs: np.ndarray | None,
    robot,
    base_T_camera: np.ndarray,
    tool_T_board: np.ndarray,
    *,
    joints: Sequence[int] = REFINED_JOINTS,
    length_joints: Sequence[int] = REFINED_LENGTHS,
    prior_sd_deg: float = PRIOR_SD_DEG,
    length_prior_sd_mm: float = LENGTH_PRIOR_SD_MM,
) -> JointOffsetRefinement:
    """Solve ``base_T_camera``, ``tool_T_board``, the zero offsets of ``joints`` and the
    origin lengths of ``length_joints`` (1-based; either may be empty) from the encoder
    readings ``q_rad`` (V, n_joints) [rad] and the usable board views ``detections`` (their
    corners; their poses are not used), through ``intrinsics`` and ``dist_coeffs`` held
    fixed, starting at the hand-eye solution ``base_T_camera`` / ``tool_T_board`` (module
    docstring); or refuse, keeping those.

    ``robot`` is the robot model (:class:`~yoeo_robot.planning.robot.RobotModel`). Raises
    :class:`InputError` for an unusable view or a joint outside the arm, ValueError for
    mismatched lengths.
    """
    from scipy.optimize import least_squares

    views = _views(q_rad, detections, board)
    chain = KinematicChain(robot)
    n_joints = chain.n_joints
    joints = _joint_list(joints, n_joints, "joints to refine")
    length_joints = _joint_list(length_joints, n_joints, "link lengths to refine")
    length_joints = tuple(j for j in length_joints if chain.origin_length_m(j) > 1e-9)
    n_off, n_len = len(joints), len(length_joints)
    K = intrinsics.matrix
    dist = None if dist_coeffs is None else np.asarray(dist_coeffs, dtype=float).ravel()
    prior = np.concatenate(
        [np.full(n_off, math.radians(prior_sd_deg)), np.full(n_len, length_prior_sd_mm * 1e-3)]
    )
    base_T_camera = np.asarray(base_T_camera, dtype=float)
    tool_T_board = np.asarray(tool_T_board, dtype=float)
    zeros = np.zeros(n_joints)
    hand_eye_rms = _rms(
        np.linalg.norm(
            _predicted_px(views, chain, K, dist, base_T_camera, tool_T_board, zeros, zeros)
            - views.pixels,
            axis=1,
        )
    )

    def refused(reason: str) -> JointOffsetRefinement:
        record = SolvedJointOffsets(
            source="refused",
            joints=joints,
            length_joints=length_joints,
            prior_sd_deg=prior_sd_deg,
            length_prior_sd_mm=length_prior_sd_mm,
            hand_eye_rms_px=hand_eye_rms,
            views=len(detections),
            note=f"refinement refused: {reason}",
        )
        return JointOffsetRefinement(record, base_T_camera, tool_T_board)

    if len(detections) < MIN_VIEWS:
        return refused(f"{len(detections)} board views (need {MIN_VIEWS})")
    if not n_off + n_len:
        return refused("no joint offset or link length to refine")

    off_index = np.array(joints, dtype=int) - 1
    len_index = np.array(length_joints, dtype=int) - 1

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        offsets, lengths = np.zeros(n_joints), np.zeros(n_joints)
        offsets[off_index] = x[_N_POSE : _N_POSE + n_off]
        lengths[len_index] = x[_N_POSE + n_off :]
        camera, mount = _perturbed(base_T_camera, x[:6]), _perturbed(tool_T_board, x[6:12])
        return camera, mount, offsets, lengths

    n_pixels = 2 * len(views.pixels)

    def residuals(x: np.ndarray, sigma_px: float) -> np.ndarray:
        predicted = _predicted_px(views, chain, K, dist, *unpack(x))
        pixel = ((predicted - views.pixels) / sigma_px).ravel()
        return np.concatenate([pixel, x[_N_POSE:] / prior])

    # the unknowns' scale: 1 mrad, 1 mm
    x = np.zeros(_N_POSE + n_off + n_len)
    scale = np.full(len(x), 1e-3)
    prior_info = np.zeros((len(x), len(x)))
    prior_info[_N_POSE:, _N_POSE:] = np.diag(1.0 / prior**2)
    # the corners' noise per coordinate: first from the views' own PnP fits, then the fit's
    pnp = np.array([d.reprojection_rms_px for d in detections], dtype=float)
    sigma = max(float(np.sqrt(np.mean(pnp**2) / 2.0)), 0.01)
    used_sigma = sigma
    result = None
    for _ in range(2):
        used_sigma = sigma
        result = least_squares(
            residuals,
            x,
            args=(sigma,),
            loss=_soft_l1_on_first(n_pixels),
            x_scale=scale,
            method="trf",
            max_nfev=100,
        )
        x = result.x
        fitted = result.fun[:n_pixels] * sigma
        # robust noise (MAD), corrected for the degrees of freedom the fit used
        mad = 1.4826 * float(np.median(np.abs(fitted)))
        sigma = max(mad * math.sqrt(n_pixels / max(n_pixels - len(x), 1)), 1e-4)
    assert result is not None
    if result.status <= 0:
        return refused(f"the least-squares solve did not converge ({result.message})")
    # the views' information (J^T J of the corners' rows, robust weights included) at the
    # noise the last fit measured; with the prior's added, the posterior's
    J = result.jac
    info_data = (J.T @ J - prior_info) * (used_sigma / sigma) ** 2
    info = info_data + prior_info
    D = np.diag(scale)
    condition = float(np.linalg.cond(D @ info_data @ D))
    if not math.isfinite(condition) or condition > MAX_CONDITION:
        return refused(
            "the views do not determine the camera, the mount, the offsets and the lengths "
            f"together (condition number {condition:.2g} > {MAX_CONDITION:.0e})"
        )
    data_sd = np.sqrt(np.diag(np.linalg.inv(info_data))[_N_POSE:])
    ratio = data_sd / prior
    worst = int(np.argmax(ratio))
    if ratio[worst] > 1.0:
        what = (
            f"joint {joints[worst]}'s zero uncertain by {math.degrees(data_sd[worst]):.3f} deg"
            if worst < n_off
            else f"joint {length_joints[worst - n_off]}'s link length uncertain by "
            f"{data_sd[worst] * 1e3:.2f} mm"
        )
        return refused(
            f"the views alone leave {what}, more than its prior: use poses that move every joint"
        )
    offset_deg = np.degrees(x[_N_POSE : _N_POSE + n_off])
    length_mm = x[_N_POSE + n_off :] * 1e3
    if n_off and np.max(np.abs(offset_deg)) > MAX_OFFSET_DEG:
        k = int(np.argmax(np.abs(offset_deg)))
        return refused(
            f"joint {joints[k]}'s zero came out at {offset_deg[k]:+.2f} deg (at most "
            f"{MAX_OFFSET_DEG:.1f}): a bad solve, not the arm"
        )
    if n_len and np.max(np.abs(length_mm)) > MAX_LENGTH_MM:
        k = int(np.argmax(np.abs(length_mm)))
        return refused(
            f"joint {length_joints[k]}'s link length came out {length_mm[k]:+.1f} mm off (at "
            f"most {MAX_LENGTH_MM:.0f}): a bad solve, not the arm"
        )
    camera, mount, offsets, lengths = unpack(x)
    refined_rms = _rms(
        np.linalg.norm(
            _predicted_px(views, chain, K, dist, camera, mount, offsets, lengths) - views.pixels,
            axis=1,
        )
    )
    if not refined_rms < hand_eye_rms:
        return refused(
            f"the corners reproject at {refined_rms:.4f} px, not below the hand-eye's "
            f"{hand_eye_rms:.4f} px"
        )
    sd = np.sqrt(np.diag(np.linalg.inv(info))[_N_POSE:])
    moved_mm, moved_deg = pose_error(camera, base_T_camera)
    record = SolvedJointOffsets(
        source="solved",
        joints=joints,
        offset_deg=tuple(float(v) for v in offset_deg),
        sd_deg=tuple(float(v) for v in np.degrees(sd[:n_off])),
        length_joints=length_joints,
        length_delta_mm=tuple(float(v) for v in length_mm),
        length_sd_mm=tuple(float(v) for v in sd[n_off:] * 1e3),
        prior_sd_deg=prior_sd_deg,
        length_prior_sd_mm=length_prior_sd_mm,
        reprojection_rms_px=refined_rms,
        hand_eye_rms_px=hand_eye_rms,
        camera_change_mm=moved_mm,
        camera_change_deg=moved_deg,
        views=len(detections),
    )
    return JointOffsetRefinement(record, camera, mount)
