"""From samples to a calibration, a comparison of methods, and the check of a calibration.

:func:`usable_samples` applies the bad-input rules (board seen in most views, at least 3
usable samples); :func:`board_views` solves the colour intrinsics from those views
(:mod:`yoeo_robot.calibration.intrinsics`) and fits the board poses with them;
:func:`solve_samples` runs the hand-eye solve and builds the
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
from yoeo_robot.calibration.result import Calibration, UsedIntrinsics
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


def solve_samples(
    sample_set: SampleSet,
    *,
    method: str = DEFAULT_METHOD,
    drop: int = 0,
    samples_dir: str | None = None,
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
) -> tuple[Calibration, HandEyeResult]:
    """Solve ``base_T_camera`` from the usable samples, their board poses fitted with the
    ``intrinsics`` of :func:`board_views`, and build the calibration record (with the
    error against the truth when the set carries one)."""
    if method not in METHODS:
        raise InputError(f"unknown method {method!r} (valid: {', '.join(METHODS)})", key="method")
    usable, used = board_views(sample_set, intrinsics=intrinsics)
    result = solve_with_drops(
        [s.base_T_tool for s in usable],
        [s.detection.camera_T_board for s in usable],
        method,
        drop=drop,
        indices=[s.index for s in usable],
    )
    simulation = None
    if sample_set.truth_base_T_camera is not None:
        error_mm, error_deg = pose_error(result.base_T_camera, sample_set.truth_base_T_camera)
        simulation = {
            "error_mm": round(error_mm, 4),
            "error_deg": round(error_deg, 5),
            "true_base_T_camera": np.round(sample_set.truth_base_T_camera, 10).tolist(),
        }
    calibration = Calibration(
        base_T_camera=result.base_T_camera,
        camera=sample_set.camera,
        robot=sample_set.robot,
        robot_id=sample_set.robot_id,
        board={k: v for k, v in sample_set.board.describe().items() if k != "source"},
        method=method,
        samples=result.n_samples,
        residual_mm=result.residual_mm,
        residual_deg=result.residual_deg,
        created_utc=utc_now(),
        tool_T_board=result.tool_T_board,
        sample_residuals=[s.to_dict() for s in result.samples],
        dropped=list(result.dropped),
        rejected=[
            {"index": s.index, "name": s.name, "reason": s.detection.reason}
            for s in sample_set.rejected
        ],
        samples_dir=samples_dir,
        simulation=simulation,
        intrinsics=used,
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
    mount it found) and the arm's forward kinematics; compare with the detection.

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
    views = []
    for s, d in zip(sample_set.samples, detections, strict=True):
        if not d.ok:
            views.append(ViewCheck(s.name, False, d.reason, None, None, None))
            continue
        predicted = camera_T_base @ s.base_T_tool @ calibration.tool_T_board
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
