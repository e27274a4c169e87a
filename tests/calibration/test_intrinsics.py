"""Colour intrinsics solved from the calibration's own board views, and their refusal.

A simulated camera whose true focal length is 1 % longer than the one it reports: the
solve recovers fx, fy and so shrinks the hand-eye error; views that cannot constrain the
intrinsics (too few, all facing the camera alike, exact nominal intrinsics) keep the
nominal ones and say why.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from yoeo_robot.calibration.board import load_board
from yoeo_robot.calibration.collect import CollectConfig, collect_samples
from yoeo_robot.calibration.detect import BoardDetection, fit_board_pose, project_points
from yoeo_robot.calibration.intrinsics import MIN_VIEWS, solve_intrinsics
from yoeo_robot.calibration.pipeline import solve_samples
from yoeo_robot.calibration.poses import default_poses
from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.geometry import make_T, rotation_about
from yoeo_robot.sim.lab import LabErrors
from yoeo_robot.sim.world import default_world

FOCAL_ERROR = 0.01
"""The true focal lengths are this much longer than the reported ones (twice a lab's)."""


@pytest.fixture(scope="module")
def long_focal_set():
    """10 views of the default poses through a camera with a 1 % longer true focal length
    (nothing else wrong: the arm is exact, so the hand-eye error is the intrinsics')."""
    from yoeo_robot.drivers import SimClock, open_driver
    from yoeo_robot.planning.robot import load_robot
    from yoeo_robot.sim.camera import SimBoardCamera

    world, board = default_world(2), load_board()
    K = world.intrinsics
    true = CameraIntrinsics(
        K.width, K.height, K.fx * (1 + FOCAL_ERROR), K.fy * (1 + FOCAL_ERROR), K.cx, K.cy
    )
    world = replace(
        world, lab=LabErrors(focal_error=np.full(2, FOCAL_ERROR), color_intrinsics=true)
    )
    robot = load_robot(world.robot)
    with open_driver("mock", clock=SimClock()) as arm:
        camera = SimBoardCamera(world, board, arm, np.random.default_rng(2))
        sample_set = collect_samples(
            arm,
            camera,
            robot,
            board,
            default_poses(board, count=10),
            CollectConfig(settle_s=0.3),
            truth_base_T_camera=world.base_T_camera,
        )
    assert camera.info.intrinsics == world.intrinsics  # the camera reports the nominal ones
    return sample_set, true


def test_solved_intrinsics_recover_a_1_percent_focal_error_and_the_pose(long_focal_set):
    sample_set, true = long_focal_set
    solved, _ = solve_samples(sample_set, intrinsics="solve")
    nominal, _ = solve_samples(sample_set, intrinsics="nominal")
    used = solved.intrinsics
    assert used is not None and used.source == "solved", used
    assert abs(used.intrinsics.fx / true.fx - 1) < 0.003
    assert abs(used.intrinsics.fy / true.fy - 1) < 0.003
    assert used.reprojection_rms_px < used.nominal_rms_px
    assert nominal.intrinsics.source == "nominal"
    assert nominal.intrinsics.intrinsics == sample_set.camera.intrinsics
    # the 1 % focal error puts the nominal calibration millimetres off; solved, it shrinks
    assert nominal.simulation["error_mm"] > 2.0
    assert solved.simulation["error_mm"] < 0.5 * nominal.simulation["error_mm"]


def test_too_few_views_keep_the_nominal_intrinsics_and_say_so(long_focal_set):
    sample_set, _ = long_focal_set
    few = replace(sample_set, samples=sample_set.samples[: MIN_VIEWS - 1])
    calibration, _ = solve_samples(few, intrinsics="solve")
    used = calibration.intrinsics
    assert used.source == "nominal"
    assert used.intrinsics == sample_set.camera.intrinsics
    assert "solve refused" in used.note and f"need {MIN_VIEWS}" in used.note
    assert "refused" in used.describe()


def _views(K: CameraIntrinsics, poses, rng) -> list[BoardDetection]:
    """The board's corners seen through ``K`` at ``poses`` (camera_T_board), with 0.05 px
    of corner noise, fitted through the exact ``K`` as the detection would."""
    board = load_board()
    corners = board.corners_board()
    ids = np.arange(len(corners))
    out = []
    for T in poses:
        px = project_points(K.matrix, None, T, corners) + rng.normal(0, 0.05, (len(ids), 2))
        out.append(fit_board_pose(px, ids, board, K, None))
    assert all(d.ok for d in out)
    return out


def _tilted_poses(n: int) -> list[np.ndarray]:
    """Board poses 0.8-1.2 m away, tilted up to 35 deg about varied axes."""
    rng = np.random.default_rng(7)
    poses = []
    for _ in range(n):
        axis = np.array([*rng.normal(size=2), 0.0])
        R = rotation_about(axis, np.radians(rng.uniform(15, 35))) @ np.diag([1.0, -1.0, -1.0])
        t = [rng.uniform(-0.15, 0.05), rng.uniform(-0.1, 0.0), rng.uniform(0.8, 1.2)]
        poses.append(make_T(R @ np.diag([1.0, -1.0, -1.0]), t))
    return poses


NOMINAL = CameraIntrinsics(1280, 720, 912.4, 910.8, 645.3, 362.7)


def test_views_facing_the_camera_alike_cannot_tell_focal_length_from_distance():
    rng = np.random.default_rng(3)
    poses = [
        make_T(np.eye(3), [rng.uniform(-0.2, 0.0), rng.uniform(-0.12, 0.0), rng.uniform(0.8, 1.2)])
        for _ in range(12)
    ]  # all parallel to the image plane, at several distances
    views = _views(NOMINAL, poses, np.random.default_rng(0))
    used, fitted = solve_intrinsics(views, load_board(), NOMINAL)
    assert used.source == "nominal" and "tilts span" in used.note
    assert fitted == views


def test_exact_nominal_intrinsics_are_kept():
    """Nothing to gain: the 4 extra unknowns fit only the corners' noise."""
    views = _views(NOMINAL, _tilted_poses(10), np.random.default_rng(1))
    used, _ = solve_intrinsics(views, load_board(), NOMINAL)
    assert used.source == "nominal" and "standard deviations" in used.note, used.note


def test_a_focal_error_is_solved_from_tilted_views():
    true = CameraIntrinsics(1280, 720, 912.4 * 1.01, 910.8 * 0.99, 648.0, 360.0)
    # corners seen through the true camera, the poses fitted through the nominal one
    board = load_board()
    exact = _views(true, _tilted_poses(10), np.random.default_rng(2))
    views = [fit_board_pose(d.corners_px, d.ids, board, NOMINAL, None) for d in exact]
    used, fitted = solve_intrinsics(views, board, NOMINAL)
    assert used.source == "solved", used.note
    K = used.intrinsics
    assert abs(K.fx / true.fx - 1) < 3e-3 and abs(K.fy / true.fy - 1) < 3e-3
    assert abs(K.cx - true.cx) < 1.0 and abs(K.cy - true.cy) < 1.0
    assert all(d.ok for d in fitted) and used.views == 10
