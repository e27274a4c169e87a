"""Find the ChArUco board in a colour image and its pose in the camera frame.

``CharucoDetector.detectBoard`` (markers, then interpolated and sub-pixel refined chessboard
corners) -> ``CharucoBoard.matchImagePoints`` -> ``solvePnPGeneric`` (IPPE: both planar
solutions, the better kept) -> Levenberg-Marquardt refinement. A view is rejected, with the
reason, when too few corners are found, the corners lie on one line, or the reprojection
error is too high (a misdetection or a smeared image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yoeo_robot.calibration.board import Board
from yoeo_robot.camera import CameraIntrinsics

__all__ = [
    "BoardDetection",
    "DetectionConfig",
    "detect_board",
    "fit_board_pose",
    "project_points",
]


@dataclass(frozen=True)
class DetectionConfig:
    """Acceptance of one view.

    Attributes:
        min_corners: fewest ChArUco corners for a pose (of the board's inner corners).
        max_reprojection_px: largest accepted RMS reprojection error of the fitted pose [px].
        min_spread: smallest ratio of the corners' second to first principal extent (0 = on
            one line, 1 = evenly spread); collinear corners leave the pose undetermined.
    """

    min_corners: int = 8
    max_reprojection_px: float = 1.0
    min_spread: float = 0.15


@dataclass(frozen=True)
class BoardDetection:
    """The board in one image.

    Attributes:
        ok: whether the view is usable.
        reason: why not (None when usable).
        camera_T_board: board pose in the camera frame (4,4), None when not found.
        corners_px: the detected ChArUco corners (N,2) [px] (integer = pixel centre).
        ids: their ids (N,), row-major over the inner corners.
        reprojection_rms_px: RMS distance of the corners to the fitted pose's projection.
    """

    ok: bool
    reason: str | None
    camera_T_board: np.ndarray | None
    corners_px: np.ndarray
    ids: np.ndarray
    reprojection_rms_px: float | None

    @property
    def n_corners(self) -> int:
        return len(self.ids)

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "reason": self.reason,
            "corners": self.n_corners,
            "reprojection_rms_px": self.reprojection_rms_px,
            "camera_T_board": None
            if self.camera_T_board is None
            else np.round(self.camera_T_board, 9).tolist(),
        }


def project_points(
    K: np.ndarray, dist: np.ndarray | None, camera_T_points: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """Pixel coordinates (N,2) of ``points`` (N,3) given in the frame ``camera_T_points``
    maps into the camera (OpenCV model with distortion ``dist``)."""
    import cv2

    rvec, _ = cv2.Rodrigues(np.asarray(camera_T_points[:3, :3], dtype=np.float64))
    tvec = np.asarray(camera_T_points[:3, 3], dtype=np.float64)
    projected, _ = cv2.projectPoints(
        np.asarray(points, dtype=np.float64).reshape(-1, 1, 3),
        rvec,
        tvec,
        np.asarray(K, dtype=np.float64),
        None if dist is None else np.asarray(dist, dtype=np.float64),
    )
    return projected.reshape(-1, 2)


def _gray(image: np.ndarray) -> np.ndarray:
    import cv2

    image = np.asarray(image)
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    raise ValueError(f"expected a (H,W) or (H,W,3) image, got shape {image.shape}")


def _spread(points: np.ndarray) -> float:
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    return float(s[1] / s[0]) if s[0] > 0 else 0.0


def detect_board(
    image: np.ndarray,
    board: Board,
    intrinsics: CameraIntrinsics,
    dist_coeffs: np.ndarray | None = None,
    config: DetectionConfig = DetectionConfig(),
) -> BoardDetection:
    """Detect ``board`` in ``image`` (H,W,3 RGB or H,W grey, uint8) and fit its pose.

    ``intrinsics`` and ``dist_coeffs`` (OpenCV order k1 k2 p1 p2 k3, None = none) describe
    the camera. Never raises for a bad view: the result says why it was rejected.
    """
    import cv2

    gray = _gray(image)
    detector = cv2.aruco.CharucoDetector(board.cv_board())
    corners, ids, _, marker_ids = detector.detectBoard(gray)
    empty = BoardDetection(False, None, None, np.zeros((0, 2)), np.zeros(0, np.int64), None)
    if ids is None or len(ids) == 0:
        markers = 0 if marker_ids is None else len(marker_ids)
        reason = (
            "no board markers found"
            if markers == 0
            else f"{markers} marker(s) found but no chessboard corners"
        )
        return _replace(empty, reason=reason)
    corners = corners.reshape(-1, 2).astype(np.float64)
    ids = ids.ravel().astype(np.int64)
    return fit_board_pose(corners, ids, board, intrinsics, dist_coeffs, config)


def fit_board_pose(
    corners_px: np.ndarray,
    ids: np.ndarray,
    board: Board,
    intrinsics: CameraIntrinsics,
    dist_coeffs: np.ndarray | None = None,
    config: DetectionConfig = DetectionConfig(),
) -> BoardDetection:
    """Fit the board pose to detected ChArUco corners ``corners_px`` (N,2) [px] with ids
    ``ids`` (N,) through the camera ``intrinsics`` / ``dist_coeffs``; the acceptance rules
    of :func:`detect_board` apply (spread, reprojection error, in front of the camera).

    Used by :func:`detect_board`, and to fit the poses of views already detected again
    with other intrinsics (the ones solved from the views). Never raises for a bad view.
    """
    import cv2

    K = intrinsics.matrix
    dist = None if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
    corners = np.asarray(corners_px, dtype=np.float64).reshape(-1, 2)
    ids = np.asarray(ids, dtype=np.int64).ravel()
    found = BoardDetection(False, None, None, corners, ids, None)
    if len(ids) < config.min_corners:
        return _replace(
            found,
            reason=f"only {len(ids)} of {board.n_corners} corners found "
            f"(need {config.min_corners})",
        )
    object_points, image_points = board.cv_board().matchImagePoints(
        corners.reshape(-1, 1, 2).astype(np.float32), ids.reshape(-1, 1).astype(np.int32)
    )
    object_points = object_points.reshape(-1, 3).astype(np.float64)
    image_points = image_points.reshape(-1, 2).astype(np.float64)
    spread = _spread(object_points[:, :2])
    if spread < config.min_spread:
        return _replace(
            found,
            reason=f"the {len(ids)} corners lie nearly on one line (spread {spread:.2f} < "
            f"{config.min_spread:.2f})",
        )
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        object_points, image_points, K, dist, flags=cv2.SOLVEPNP_IPPE
    )
    if n == 0:
        return _replace(found, reason="PnP found no pose")
    best: tuple[float, np.ndarray] | None = None
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        rvec, tvec = cv2.solvePnPRefineLM(object_points, image_points, K, dist, rvec, tvec)
        R, _ = cv2.Rodrigues(rvec)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = tvec.ravel()
        rms = _rms(K, dist, T, object_points, image_points)
        if best is None or rms < best[0]:
            best = (rms, T)
    assert best is not None
    rms, T = best
    if T[2, 3] <= 0:
        return _replace(found, reason="PnP put the board behind the camera")
    if rms > config.max_reprojection_px:
        return _replace(
            found,
            camera_T_board=T,
            reprojection_rms_px=rms,
            reason=f"reprojection error {rms:.2f} px over {config.max_reprojection_px:.2f} px",
        )
    return BoardDetection(True, None, T, corners, ids, rms)


def _rms(K, dist, T, object_points, image_points) -> float:
    projected = project_points(K, dist, T, object_points)
    return float(np.sqrt(np.mean(np.sum((projected - image_points) ** 2, axis=1))))


def _replace(detection: BoardDetection, **changes) -> BoardDetection:
    from dataclasses import replace

    return replace(detection, **changes)
