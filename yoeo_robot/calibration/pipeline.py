"""From samples to a calibration, a comparison of methods, and the check of a calibration.

:func:`usable_samples` applies the bad-input rules (board seen in most views, at least 3
usable samples); :func:`board_views` solves the colour intrinsics from those views
(:mod:`yoeo_robot.calibration.intrinsics`) and fits the board poses with them;
:func:`solve_samples` runs the hand-eye solve, refines the joint zero offsets with it
(:mod:`yoeo_robot.calibration.joint_offsets`) and builds the
:class:`~yoeo_robot.calibration.result.Calibration`; :func:`compare_methods` solves the same
samples with every OpenCV method; :func:`check_calibration` measures how well an existing
calibration predicts the board in new views.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from yoeo_robot.calibration.detect import project_points
from yoeo_robot.calibration.errors import BoardNotVisible, TooFewSamples
from yoeo_robot.calibration.intrinsics import (
    DEFAULT_INTRINSICS_MODE,
    INTRINSICS_MODES,
    nominal_intrinsics,
    refit_views,
    solve_intrinsics,
)
from yoeo_robot.calibration.joint_offsets import (
    DEFAULT_JOINT_OFFSETS_MODE,
    JOINT_OFFSETS_MODES,
    KinematicChain,
    off_joint_offsets,
    refine_joint_offsets,
)
from yoeo_robot.calibration.result import Calibration, SolvedJointOffsets, UsedIntrinsics
from yoeo_robot.calibration.samples import CalibrationSample, SampleSet, utc_now
from yoeo_robot.calibration.solve import (
    DEFAULT_METHOD,
    METHODS,
    MIN_SAMPLES,
    HandEyeResult,
    pose_error,
    solve_with_drops,
)
from yoeo_robot.errors import InputError
from yoeo_robot.geometry import invert

__all__ = [
    "CheckReport",
    "MethodReport",
    "ViewCheck",
    "board_views",
    "check_calibration",
    "compare_methods",
    "model_frame_truth",
    "solve_samples",
    "usable_samples",
]

MIN_VISIBLE_FRACTION = 0.5
"""The board must be usable in at least this share of the views."""


def _rejections(sample_set: SampleSet) -> str:
    parts = [f"{s.name}: {s.detection.reason}" for s in sample_set.rejected[:6]]
    more = len(sample_set.rejected) - len(parts)
    return "; ".join(parts) + (f"; +{more} more" if more > 0 else "")


def usable_samples(
    sample_set: SampleSet, *, min_fraction: float = MIN_VISIBLE_FRACTION
) -> list[CalibrationSample]:
    """The samples a solve may use.

    Raises :class:`BoardNotVisible` (exit 3) when the board was usable in fewer than
    ``min_fraction`` of the views, :class:`TooFewSamples` below 3 usable samples.
    """
    total = len(sample_set.samples)
    usable = sample_set.usable
    hint = (
        "check that the board faces the camera, is in focus and evenly lit, and that "
        "camera_position_m in the poses file is near the tripod"
    )
    if total and len(usable) < min_fraction * total:
        raise BoardNotVisible(
            f"board usable in only {len(usable)} of {total} views "
            f"(need {math.ceil(min_fraction * total)}): {_rejections(sample_set)}",
            key="views",
            hint=hint,
        )
    if len(usable) < MIN_SAMPLES:
        skipped = f"; {len(sample_set.skipped)} pose(s) skipped" if sample_set.skipped else ""
        raise TooFewSamples(
            f"{len(usable)} usable sample(s) of {total} view(s){skipped}; the hand-eye solve "
            f"needs at least {MIN_SAMPLES}",
            key="samples",
            hint=hint,
        )
    return usable


def board_views(
    sample_set: SampleSet, *, intrinsics: str = DEFAULT_INTRINSICS_MODE
) -> tuple[list[CalibrationSample], UsedIntrinsics]:
    """The usable samples (:func:`usable_samples`) with their board poses fitted with the
    intrinsics the solve uses, and those intrinsics.

    ``intrinsics``: ``solve`` (from these views, :func:`~yoeo_robot.calibration.intrinsics.
    solve_intrinsics`; the nominal ones when it refuses, saying why) or ``nominal`` (the
    camera's reported ones, the views as detected).
    """
    if intrinsics not in INTRINSICS_MODES:
        raise InputError(
            f"unknown intrinsics {intrinsics!r} (valid: {', '.join(INTRINSICS_MODES)})",
            key="intrinsics",
        )
    usable = usable_samples(sample_set)
    detections = [s.detection for s in usable]
    camera = sample_set.camera
    if intrinsics == "nominal":
        return usable, nominal_intrinsics(detections, camera.intrinsics, "--intrinsics nominal")
    used, refit = solve_intrinsics(
        detections, sample_set.board, camera.intrinsics, camera.dist_coeffs
    )
    return [replace(s, detection=d) for s, d in zip(usable, refit, strict=True)], used


def model_frame_truth(
    truth_base_T_camera: np.ndarray,
    robot,
    encoder_offset_rad: np.ndarray,
    link_length_delta_m: np.ndarray,
) -> np.ndarray:
    """The true camera pose in the base frame the robot model sees (simulation only).

    Of a lab's kinematic errors, joint 1's zero offset and the length of joint 2's origin
    (the shoulder height along the base z axis) turn and lift everything the arm does
    exactly as a camera turned and lowered the other way would look: no calibration from
    board views can tell them apart (:mod:`~yoeo_robot.calibration.joint_offsets`), and a
    planner that uses the robot model needs the camera where that model's base frame sees
    it, ``inv(G) base_T_camera`` with ``FK_true(q) = G FK_model(q)`` for those two errors.

    ``encoder_offset_rad``, ``link_length_delta_m``: the lab's true errors per joint (6,),
    the second's joint k entry being joint k's origin (a 7th, the tool frame's, is
    ignored).
    """
    # joint 6's offset and the tool frame's length stay in the board mount, not the camera
    offsets = np.zeros(robot.n_joints)
    lengths = np.zeros(robot.n_joints)
    offsets[0] = np.asarray(encoder_offset_rad, dtype=float)[0]
    lengths[1] = np.asarray(link_length_delta_m, dtype=float)[1]
    chain = KinematicChain(robot)
    chain.set_lengths(lengths)
    q = np.asarray(robot.home_q, dtype=float)
    G = chain.fk(q, offsets) @ invert(robot.fk(q))
    return invert(G) @ np.asarray(truth_base_T_camera, dtype=float)


def _refined(
    sample_set: SampleSet,
    used: list[CalibrationSample],
    intrinsics: UsedIntrinsics,
    result: HandEyeResult,
) -> tuple[SolvedJointOffsets, np.ndarray, np.ndarray]:
    from yoeo_robot.planning.robot import load_robot

    refinement = refine_joint_offsets(
        [s.q_rad for s in used],
        [s.detection for s in used],
        sample_set.board,
        intrinsics.intrinsics,
        sample_set.camera.dist_coeffs,
        load_robot(sample_set.robot),
        result.base_T_camera,
        result.tool_T_board,
    )
    return refinement.offsets, refinement.base_T_camera, refinement.tool_T_board


def _simulation(
    sample_set: SampleSet, base_T_camera: np.ndarray, hand_eye: HandEyeResult, refined: bool
) -> dict | None:
    truth = sample_set.truth_base_T_camera
    if truth is None:
        return None
    error_mm, error_deg = pose_error(base_T_camera, truth)
    out = {
        "error_mm": round(error_mm, 4),
        "error_deg": round(error_deg, 5),
        "true_base_T_camera": np.round(truth, 10).tolist(),
    }
    if refined:
        mm, deg = pose_error(hand_eye.base_T_camera, truth)
        out["hand_eye_error_mm"], out["hand_eye_error_deg"] = round(mm, 4), round(deg, 5)
    if sample_set.truth_encoder_offset_rad is not None:
        from yoeo_robot.planning.robot import load_robot

        offsets = np.asarray(sample_set.truth_encoder_offset_rad, dtype=float)
        lengths = (
            np.zeros(7)
            if sample_set.truth_link_length_delta_m is None
            else np.asarray(sample_set.truth_link_length_delta_m, dtype=float)
        )
        seen = model_frame_truth(truth, load_robot(sample_set.robot), offsets, lengths)
        mm, deg = pose_error(base_T_camera, seen)
        out["model_frame_error_mm"], out["model_frame_error_deg"] = round(mm, 4), round(deg, 5)
        if refined:
            mm, deg = pose_error(hand_eye.base_T_camera, seen)
            out["hand_eye_model_frame_error_mm"] = round(mm, 4)
            out["hand_eye_model_frame_error_deg"] = round(deg, 5)
        out["true_joint_offsets_deg"] = np.round(np.degrees(offsets), 5).tolist()
        out["true_link_length_delta_mm"] = np.round(lengths * 1e3, 4).tolist()
    return out


def solve_samples(
    sample_set: SampleSet,
    *,
    method: str = DEFAULT_METHOD,
    drop: int = 0,
    samples_dir: str | None = None,
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
    joint_offsets: str = DEFAULT_JOINT_OFFSETS_MODE,
) -> tuple[Calibration, HandEyeResult]:
    """Solve ``base_T_camera`` from the usable samples, their board poses fitted with the
    ``intrinsics`` of :func:`board_views`, refine it with the joint zero offsets and link
    lengths (``joint_offsets``: ``solve``, or ``off`` for the plain hand-eye; the
    hand-eye's when the refinement refuses, saying why) and build the calibration record
    (with the error against the truth when the set carries one). The returned
    :class:`HandEyeResult` is the hand-eye's (its residuals are the record's)."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r} (valid: {', '.join(METHODS)})", key="method")
    if joint_offsets not in JOINT_OFFSETS_MODES:
        raise InputError(
            f"unknown joint_offsets {joint_offsets!r} (valid: {', '.join(JOINT_OFFSETS_MODES)})",
            key="joint_offsets",
        )
    usable, used = board_views(sample_set, intrinsics=intrinsics)
    result = solve_with_drops(
        [s.base_T_tool for s in usable],
        [s.detection.camera_T_board for s in usable],
        method,
        drop=drop,
        indices=[s.index for s in usable],
    )
    base_T_camera, tool_T_board = result.base_T_camera, result.tool_T_board
    if joint_offsets == "off":
        offsets = off_joint_offsets()
    else:
        kept = {r.index for r in result.samples}
        offsets, base_T_camera, tool_T_board = _refined(
            sample_set, [s for s in usable if s.index in kept], used, result
        )
    calibration = Calibration(
        base_T_camera=base_T_camera,
        camera=sample_set.camera,
        robot=sample_set.robot,
        robot_id=sample_set.robot_id,
        board={k: v for k, v in sample_set.board.describe().items() if k != "source"},
        method=method,
        samples=result.n_samples,
        residual_mm=result.residual_mm,
        residual_deg=result.residual_deg,
        created_utc=utc_now(),
        tool_T_board=tool_T_board,
        sample_residuals=[s.to_dict() for s in result.samples],
        dropped=list(result.dropped),
        rejected=[
            {"index": s.index, "name": s.name, "reason": s.detection.reason}
            for s in sample_set.rejected
        ],
        samples_dir=samples_dir,
        simulation=_simulation(sample_set, base_T_camera, result, offsets.solved),
        intrinsics=used,
        joint_offsets=offsets,
    )
    return calibration, result


@dataclass(frozen=True)
class MethodReport:
    """One method on one sample set: error against the truth (None without one),
    residuals and the time of the OpenCV call."""

    method: str
    error_mm: float | None
    error_deg: float | None
    residual_mm: float
    residual_deg: float
    solve_ms: float

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "error_mm": None if self.error_mm is None else round(self.error_mm, 4),
            "error_deg": None if self.error_deg is None else round(self.error_deg, 5),
            "residual_mm": round(self.residual_mm, 4),
            "residual_deg": round(self.residual_deg, 5),
            "solve_ms": round(self.solve_ms, 3),
        }


def compare_methods(
    sample_set: SampleSet,
    *,
    drop: int = 0,
    repeats: int = 5,
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
) -> list[MethodReport]:
    """Every OpenCV method on the same usable samples (board poses as :func:`board_views`
    fits them); the solve time is the median of ``repeats`` calls [ms]."""
    usable, _ = board_views(sample_set, intrinsics=intrinsics)
    tools = [s.base_T_tool for s in usable]
    views = [s.detection.camera_T_board for s in usable]
    out = []
    for method in METHODS:
        times = []
        result = None
        for _ in range(max(1, repeats)):
            result = solve_with_drops(tools, views, method, drop=drop)
            times.append(result.solve_time_s)
        assert result is not None
        error = (None, None)
        if sample_set.truth_base_T_camera is not None:
            error = pose_error(result.base_T_camera, sample_set.truth_base_T_camera)
        out.append(
            MethodReport(
                method,
                error[0],
                error[1],
                result.residual_mm,
                result.residual_deg,
                float(np.median(times)) * 1000.0,
            )
        )
    return out


@dataclass(frozen=True)
class ViewCheck:
    """How well the calibration predicts the board in one view.

    Attributes:
        name: the pose.
        ok: whether the board was detected (the figures below are None otherwise).
        reason: why not.
        translation_mm, rotation_deg: predicted vs detected board pose.
        reprojection_px: RMS distance of the detected corners to their predicted pixels.
    """

    name: str
    ok: bool
    reason: str | None
    translation_mm: float | None
    rotation_deg: float | None
    reprojection_px: float | None


@dataclass(frozen=True)
class CheckReport:
    """``calibrate --check``: per-view results and their summary (mean and max)."""

    views: tuple[ViewCheck, ...]
    mean_mm: float
    max_mm: float
    mean_deg: float
    max_deg: float
    mean_px: float
    max_px: float
    truth_error_mm: float | None = None
    truth_error_deg: float | None = None

    def to_dict(self) -> dict:
        return {
            "views": [v.__dict__ for v in self.views],
            "mean_mm": self.mean_mm,
            "max_mm": self.max_mm,
            "mean_deg": self.mean_deg,
            "max_deg": self.max_deg,
            "mean_px": self.mean_px,
            "max_px": self.max_px,
            "truth_error_mm": self.truth_error_mm,
            "truth_error_deg": self.truth_error_deg,
        }


def check_calibration(calibration: Calibration, sample_set: SampleSet) -> CheckReport:
    """Predict the board in each new view from the calibration (``base_T_camera`` and the
    mount it found) and the arm's forward kinematics (with the calibration's joint offsets
    and link lengths, when it solved them); compare with the detection.

    Raises :class:`InputError` when the file holds no ``tool_T_board`` and
    :class:`TooFewSamples` when the board was found in no view.
    """
    if calibration.tool_T_board is None:
        raise InputError(
            "holds no tool_T_board (written by another tool?); --check needs the board mount",
            path=calibration.path,
            key="tool_T_board",
        )
    camera_T_base = invert(calibration.base_T_camera)
    intrinsics = sample_set.camera.intrinsics
    dist = sample_set.camera.dist_coeffs
    used = calibration.intrinsics
    if (
        used is not None
        and used.source == "solved"
        and (used.intrinsics.width, used.intrinsics.height) == (intrinsics.width, intrinsics.height)
    ):
        intrinsics = used.intrinsics  # the poses the calibration was solved with
    K = intrinsics.matrix
    corners = sample_set.board.corners_board()
    detections = [s.detection for s in sample_set.samples]
    if intrinsics != sample_set.camera.intrinsics:
        detections = [
            d if not d.ok else refit_views([d], sample_set.board, intrinsics, dist)[0]
            for d in detections
        ]
    # with solved joint offsets and link lengths the mount goes with the refined FK
    tool_pose = None
    if calibration.joint_offsets is not None and calibration.joint_offsets.solved:
        from yoeo_robot.planning.robot import load_robot

        chain = KinematicChain(load_robot(sample_set.robot))
        chain.set_lengths(calibration.joint_offsets.length_deltas_m(chain.n_joints))
        offsets = calibration.joint_offsets.offsets_rad(chain.n_joints)

        def tool_pose(q: np.ndarray) -> np.ndarray:
            return chain.fk(q, offsets)

    views = []
    for s, d in zip(sample_set.samples, detections, strict=True):
        if not d.ok:
            views.append(ViewCheck(s.name, False, d.reason, None, None, None))
            continue
        base_T_tool = s.base_T_tool if tool_pose is None else tool_pose(s.q_rad)
        predicted = camera_T_base @ base_T_tool @ calibration.tool_T_board
        mm, deg = pose_error(predicted, d.camera_T_board)
        pixels = project_points(K, dist, predicted, corners[d.ids])
        px = float(np.sqrt(np.mean(np.sum((pixels - d.corners_px) ** 2, axis=1))))
        views.append(ViewCheck(s.name, True, None, mm, deg, px))
    good = [v for v in views if v.ok]
    if not good:
        raise TooFewSamples(
            f"board found in none of the {len(views)} check views: {_rejections(sample_set)}",
            key="views",
        )
    mm = np.array([v.translation_mm for v in good])
    deg = np.array([v.rotation_deg for v in good])
    px = np.array([v.reprojection_px for v in good])
    truth = (None, None)
    if sample_set.truth_base_T_camera is not None:
        truth = pose_error(calibration.base_T_camera, sample_set.truth_base_T_camera)
    return CheckReport(
        views=tuple(views),
        mean_mm=float(mm.mean()),
        max_mm=float(mm.max()),
        mean_deg=float(deg.mean()),
        max_deg=float(deg.max()),
        mean_px=float(px.mean()),
        max_px=float(px.max()),
        truth_error_mm=truth[0],
        truth_error_deg=truth[1],
    )
