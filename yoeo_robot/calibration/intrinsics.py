"""Solve the colour camera's intrinsics from the calibration's own board views.

A camera's reported (factory) intrinsics are off by about half a percent in focal length
and a few pixels in principal point; through the board poses that error puts
``base_T_camera`` several millimetres off (docs/physics.md, "A lab's errors"). The
calibration's views show the board tilted about several axes at several distances, which
is what a planar (Zhang) camera calibration needs, so :func:`solve_intrinsics` runs
OpenCV's ``calibrateCameraExtended`` on the detected ChArUco corners: fx, fy, cx, cy free,
started at the nominal ones (``CALIB_USE_INTRINSIC_GUESS``), distortion held at the
camera's reported coefficients (the simulated camera has none; a RealSense colour stream
reports its own). Every view's board pose is then fitted again with the solved intrinsics.

The solved intrinsics are refused, and the nominal ones kept (the outcome says why), when
the views do not constrain them: fewer than :data:`MIN_VIEWS` views, board tilts spread
less than :data:`MIN_TILT_SPREAD_DEG`, a focal length uncertain by more than
:data:`MAX_FOCAL_SD_PERCENT`, a change beyond :data:`MAX_FOCAL_CHANGE` /
:data:`MAX_PRINCIPAL_SHIFT`, a reprojection RMS not below the nominal one's, or a change
from the nominal ones that is within the solve's own noise (no parameter moved by
:data:`MIN_SIGNIFICANCE` standard deviations: the nominal ones are then as good, and the
solved ones would only add that noise).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from yoeo_robot.calibration.board import Board
from yoeo_robot.calibration.detect import BoardDetection, DetectionConfig, fit_board_pose
from yoeo_robot.calibration.result import UsedIntrinsics
from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import InputError

__all__ = [
    "DEFAULT_INTRINSICS_MODE",
    "INTRINSICS_MODES",
    "MAX_FOCAL_CHANGE",
    "MAX_FOCAL_SD_PERCENT",
    "MAX_PRINCIPAL_SHIFT",
    "MIN_SIGNIFICANCE",
    "MIN_TILT_SPREAD_DEG",
    "MIN_VIEWS",
    "nominal_intrinsics",
    "refit_views",
    "solve_intrinsics",
]

INTRINSICS_MODES = ("solve", "nominal")
"""``calibrate --intrinsics``: solve them from the board views, or use the camera's."""
DEFAULT_INTRINSICS_MODE = "solve"
"""Chosen by measurement (docs/physics.md, "Calibration in the physics world"): in the
physics world with a lab's errors, seeds 0-9, solving takes the median error against the
true camera pose from 7.7 mm / 0.48 deg to 5.8 mm / 0.27 deg (worst 13.4 mm / 1.06 deg to
10.3 mm / 0.45 deg); in the exact kinematic
world the significance gate refuses the solve, so nothing changes there."""

MIN_VIEWS = 10
"""Fewest board views for a solve. Measured in the exact kinematic world (seed 0): the
first 6 default poses solved fx 0.5 % off (passing the significance gate) and moved the
hand-eye error from 0.13 to 4.7 mm; 8 and more were refused there, as they should be."""
MIN_TILT_SPREAD_DEG = 15.0
"""Smallest largest angle between two views' board normals [deg]: boards all facing the
camera the same way cannot tell focal length from distance (the default poses span about
60 deg)."""
MAX_FOCAL_SD_PERCENT = 0.3
"""Largest standard deviation of the solved fx, fy [%]: above it the views say less about
the focal length than a factory calibration (~0.5 %); 18 default views give ~0.1 %."""
MIN_SIGNIFICANCE = 3.0
"""Some intrinsic must move from the nominal value by this many of its standard deviations
(OpenCV's, from the corners' residuals): with exact nominal intrinsics the solve moved them
by at most 1.5 sigma (kinematic world, seeds 0-2, 18 views), a lab's errors by 5-10; a
lower RMS alone does not tell (4 extra unknowns always lower it a little, and a focal
error is mostly absorbed by the board's distance: 1 % lowers the RMS by only ~10 %)."""
MAX_FOCAL_CHANGE = 0.05
"""Largest relative change of fx or fy from the nominal ones: a real camera's reported
intrinsics are not 5 % off; a larger change is a bad solve."""
MAX_PRINCIPAL_SHIFT = 0.05
"""Largest principal point shift, as a share of the image width / height."""


def _overall_rms(detections: Sequence[BoardDetection]) -> float:
    """RMS over all corners of the views' per-view RMS reprojection errors [px]."""
    n = np.array([d.n_corners for d in detections], dtype=float)
    rms = np.array([d.reprojection_rms_px for d in detections], dtype=float)
    return float(np.sqrt(np.sum(n * rms**2) / np.sum(n)))


def refit_views(
    detections: Sequence[BoardDetection],
    board: Board,
    intrinsics: CameraIntrinsics,
    dist_coeffs: np.ndarray | None,
    config: DetectionConfig = DetectionConfig(),
) -> list[BoardDetection]:
    """The views' board poses fitted again with ``intrinsics`` (same corners)."""
    return [
        fit_board_pose(d.corners_px, d.ids, board, intrinsics, dist_coeffs, config)
        for d in detections
    ]


def nominal_intrinsics(
    detections: Sequence[BoardDetection], nominal: CameraIntrinsics, note: str | None = None
) -> UsedIntrinsics:
    """The camera's reported intrinsics as used, with the views' reprojection RMS."""
    usable = [d for d in detections if d.ok]
    return UsedIntrinsics(
        intrinsics=nominal,
        source="nominal",
        reprojection_rms_px=_overall_rms(usable) if usable else None,
        nominal_rms_px=_overall_rms(usable) if usable else None,
        views=len(usable),
        note=note,
    )


def _tilt_spread_deg(detections: Sequence[BoardDetection]) -> float:
    normals = np.array([d.camera_T_board[:3, 2] for d in detections])
    cosines = np.clip(normals @ normals.T, -1.0, 1.0)
    return math.degrees(float(np.arccos(cosines.min())))


def solve_intrinsics(
    detections: Sequence[BoardDetection],
    board: Board,
    nominal: CameraIntrinsics,
    dist_coeffs: np.ndarray | None = None,
    config: DetectionConfig = DetectionConfig(),
) -> tuple[UsedIntrinsics, list[BoardDetection]]:
    """Solve fx, fy, cx, cy from the usable board views ``detections`` (fitted with the
    ``nominal`` intrinsics), or refuse (module docstring).

    Returns the intrinsics used and the views fitted with them, in the given order (the
    given detections, unchanged, when the nominal ones are kept). Raises
    :class:`InputError` when a detection is not usable.
    """
    import cv2

    views = list(detections)
    if any(not d.ok for d in views):
        raise InputError("solve_intrinsics takes usable views only", key="views")

    def keep(reason: str) -> tuple[UsedIntrinsics, list[BoardDetection]]:
        return nominal_intrinsics(views, nominal, note=f"solve refused: {reason}"), views

    if len(views) < MIN_VIEWS:
        return keep(f"{len(views)} board views (need {MIN_VIEWS})")
    spread = _tilt_spread_deg(views)
    if spread < MIN_TILT_SPREAD_DEG:
        return keep(
            f"the board tilts span only {spread:.1f} deg (need {MIN_TILT_SPREAD_DEG:.0f}): "
            "focal length and distance cannot be told apart"
        )
    corners = board.corners_board()
    object_points = [corners[d.ids].astype(np.float32).reshape(-1, 1, 3) for d in views]
    image_points = [d.corners_px.astype(np.float32).reshape(-1, 1, 2) for d in views]
    dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel()
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
        | cv2.CALIB_FIX_TANGENT_DIST
    )
    try:
        out = cv2.calibrateCameraExtended(
            object_points,
            image_points,
            (nominal.width, nominal.height),
            nominal.matrix.copy(),
            dist.copy(),
            flags=flags,
        )
    except cv2.error as exc:
        return keep(f"OpenCV's camera calibration failed ({str(exc).strip()[:80]})")
    K, sd = np.asarray(out[1], dtype=float), np.asarray(out[5], dtype=float).ravel()
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        return keep("the camera calibration gave no finite intrinsics")
    solved = CameraIntrinsics.from_matrix(K, nominal.width, nominal.height)
    values = f"fx {solved.fx:.2f}, fy {solved.fy:.2f}, cx {solved.cx:.2f}, cy {solved.cy:.2f}"
    change = max(abs(solved.fx / nominal.fx - 1.0), abs(solved.fy / nominal.fy - 1.0))
    if change > MAX_FOCAL_CHANGE:
        return keep(
            f"the solved focal length ({values}) is {100 * change:.1f} % from the nominal one "
            f"(at most {100 * MAX_FOCAL_CHANGE:.0f} %)"
        )
    shift = max(
        abs(solved.cx - nominal.cx) / nominal.width, abs(solved.cy - nominal.cy) / nominal.height
    )
    if shift > MAX_PRINCIPAL_SHIFT:
        return keep(
            f"the solved principal point ({values}) moved {100 * shift:.1f} % of the image "
            f"(at most {100 * MAX_PRINCIPAL_SHIFT:.0f} %)"
        )
    focal_sd = 100.0 * max(sd[0] / solved.fx, sd[1] / solved.fy)
    if not math.isfinite(focal_sd) or focal_sd > MAX_FOCAL_SD_PERCENT:
        return keep(
            f"the views leave the focal length uncertain by {focal_sd:.2f} % "
            f"(at most {MAX_FOCAL_SD_PERCENT} %)"
        )
    refit = refit_views(views, board, solved, dist_coeffs, config)
    failed = [k for k, d in enumerate(refit) if not d.ok]
    if failed:
        return keep(f"view {failed[0]} no longer fits with {values}: {refit[failed[0]].reason}")
    nominal_rms, solved_rms = _overall_rms(views), _overall_rms(refit)
    if not solved_rms < nominal_rms:
        return keep(
            f"the solved intrinsics ({values}) reproject at {solved_rms:.4f} px, not below "
            f"the nominal ones' {nominal_rms:.4f} px"
        )
    delta = np.array(
        [solved.fx - nominal.fx, solved.fy - nominal.fy, solved.cx - nominal.cx,
         solved.cy - nominal.cy]
    )  # fmt: skip
    significance = float(np.max(np.abs(delta) / np.maximum(sd[:4], 1e-12)))
    if significance < MIN_SIGNIFICANCE:
        return keep(
            f"the solved intrinsics ({values}) differ from the nominal ones by at most "
            f"{significance:.1f} standard deviations (need {MIN_SIGNIFICANCE:.0f}): within "
            "the solve's noise, the nominal ones are as good"
        )
    used = UsedIntrinsics(
        intrinsics=solved,
        source="solved",
        reprojection_rms_px=solved_rms,
        nominal_rms_px=nominal_rms,
        views=len(views),
    )
    return used, refit
