"""The joint zero offset (and link length) refinement on simulated board views.

The views are made without rendering: the board corners of the default calibration poses,
seen from the simulated tripod camera through an arm whose encoders read zero off and whose
links are longer than the robot model's (the simulated lab's own chain,
:func:`~yoeo_robot.sim.lab.chain_tool_pose`, an implementation independent of the one under
test), with 0.05 px of corner noise. The hand-eye solve then uses the model's FK, as a lab
does, and the refinement must find the injected errors and the true camera again.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoeo_robot.calibration.board import load_board
from yoeo_robot.calibration.detect import fit_board_pose, project_points
from yoeo_robot.calibration.errors import DegenerateMotion
from yoeo_robot.calibration.joint_offsets import (
    MIN_VIEWS,
    KinematicChain,
    refine_joint_offsets,
    reprojection_residuals_px,
)
from yoeo_robot.calibration.poses import default_poses
from yoeo_robot.calibration.solve import pose_error, solve_eye_to_hand
from yoeo_robot.geometry import invert
from yoeo_robot.sim.lab import LabErrors, chain_tool_pose
from yoeo_robot.sim.world import default_world, true_tool_T_board

OFFSETS_DEG = np.array([0.0, 0.25, -0.3, 0.2, -0.15, 0.0])
"""Injected encoder zero offsets, joints 1-6 (about a lab's 0.2 deg spread)."""
LENGTHS_MM = np.array([0.0, 0.0, 1.5, -0.8, -1.2, 0.6, 0.0])
"""Injected joint origin length errors, joint_1 .. joint_6 and the tool frame."""


@pytest.fixture(scope="module")
def rig():
    """The robot model, the board, the simulated camera (pose and intrinsics), the true
    board mount and the joint readings of the 18 default poses (IK of the model)."""
    from yoeo_robot.planning.ik import ik_candidates
    from yoeo_robot.planning.robot import load_robot

    world, board = default_world(0), load_board()
    robot = load_robot(world.robot)
    q, readings = robot.home_q, []
    for target in default_poses(board):
        q = ik_candidates(robot, target.base_T_tool, q, 1)[0].q
        readings.append(q)
    return robot, board, world, true_tool_T_board(world, board), readings


def _views(rig, offsets_deg, lengths_mm, *, seed=0, noise_px=0.05):
    """The board views (detections) of the arm with these errors at the rig's readings."""
    robot, board, world, mount, readings = rig
    lab = LabErrors(
        encoder_offset_rad=np.radians(offsets_deg), link_length_delta_m=np.asarray(lengths_mm) / 1e3
    )
    rng = np.random.default_rng(seed)
    corners = board.corners_board()
    ids = np.arange(len(corners))
    K = world.intrinsics
    views = []
    for q in readings:
        camera_T_board = world.camera_T_base @ chain_tool_pose(robot.name, q, lab) @ mount
        px = project_points(K.matrix, None, camera_T_board, corners)
        views.append(fit_board_pose(px + rng.normal(0, noise_px, px.shape), ids, board, K))
    assert all(v.ok for v in views)
    return views


def _solve(rig, views, readings=None, **kwargs):
    robot, board, world, _, all_readings = rig
    readings = all_readings if readings is None else readings
    hand_eye = solve_eye_to_hand([robot.fk(q) for q in readings], [v.camera_T_board for v in views])
    refined = refine_joint_offsets(
        readings,
        views,
        board,
        world.intrinsics,
        None,
        robot,
        hand_eye.base_T_camera,
        hand_eye.tool_T_board,
        **kwargs,
    )
    return hand_eye, refined


def test_injected_offsets_and_lengths_are_recovered_and_the_camera_with_them(rig):
    _, _, world, mount, _ = rig
    views = _views(rig, OFFSETS_DEG, LENGTHS_MM)
    hand_eye, refined = _solve(rig, views)
    record = refined.offsets
    assert record.solved, record.note
    assert record.joints == (2, 3, 4, 5) and record.length_joints == (3, 4, 5, 6)
    np.testing.assert_allclose(record.offset_deg, OFFSETS_DEG[1:5], atol=0.01)
    np.testing.assert_allclose(record.length_delta_mm, LENGTHS_MM[2:6], atol=0.1)
    # the standard errors are honest for image noise alone: every error within 4 of them
    errors = np.abs(np.array(record.offset_deg) - OFFSETS_DEG[1:5])
    assert np.all(errors < 4 * np.array(record.sd_deg) + 1e-4), (errors, record.sd_deg)
    # joints 1 and 6 are exact here, so the camera and the mount come out true
    before = pose_error(hand_eye.base_T_camera, world.base_T_camera)
    after = pose_error(refined.base_T_camera, world.base_T_camera)
    assert before[0] > 2.0 and before[1] > 0.1
    assert after[0] < 0.3 and after[1] < 0.02
    assert pose_error(refined.tool_T_board, mount)[0] < 0.3
    assert record.reprojection_rms_px < 0.1 < record.hand_eye_rms_px
    assert record.camera_change_mm == pytest.approx(
        pose_error(refined.base_T_camera, hand_eye.base_T_camera)[0]
    )


def test_an_exact_arm_stays_at_the_exact_answer(rig):
    _, _, world, _, _ = rig
    views = _views(rig, np.zeros(6), np.zeros(7), seed=1)
    hand_eye, refined = _solve(rig, views)
    record = refined.offsets
    assert record.solved, record.note
    assert np.max(np.abs(record.offset_deg)) < 0.01
    assert np.max(np.abs(record.length_delta_mm)) < 0.05
    before = pose_error(hand_eye.base_T_camera, world.base_T_camera)
    after = pose_error(refined.base_T_camera, world.base_T_camera)
    assert after[0] < max(before[0], 0.1) and after[1] < max(before[1], 0.01)
    assert after[0] < 0.2 and after[1] < 0.015


def test_joint_1_is_confounded_with_the_camera_and_its_errors_stay_there(rig):
    """Joint 1's zero turns the arm about the base z axis: the refinement leaves it in the
    camera pose (turned by it), the other joints are still recovered."""
    _, _, world, _, _ = rig
    offsets = OFFSETS_DEG.copy()
    offsets[0] = 0.3
    _, refined = _solve(rig, _views(rig, offsets, LENGTHS_MM))
    assert refined.offsets.solved
    np.testing.assert_allclose(refined.offsets.offset_deg, offsets[1:5], atol=0.01)
    # the camera is the true one turned by joint 1's offset about the base z axis
    robot = rig[0]
    chain = KinematicChain(robot)
    q = robot.home_q
    G = chain.fk(q, np.radians([0.3, 0, 0, 0, 0, 0])) @ invert(robot.fk(q))
    assert pose_error(refined.base_T_camera, invert(G) @ world.base_T_camera)[0] < 0.3
    assert pose_error(refined.base_T_camera, world.base_T_camera)[0] > 3.0


def test_asking_for_joint_1_is_refused_as_ill_conditioned(rig):
    views = _views(rig, OFFSETS_DEG, LENGTHS_MM)
    hand_eye, refined = _solve(rig, views, joints=(1, 2), length_joints=())
    record = refined.offsets
    assert record.source == "refused" and "condition number" in record.note, record.note
    np.testing.assert_array_equal(refined.base_T_camera, hand_eye.base_T_camera)
    np.testing.assert_array_equal(refined.tool_T_board, hand_eye.tool_T_board)
    assert "refused" in record.describe()


def test_too_few_views_keep_the_hand_eye_and_say_so(rig):
    views = _views(rig, OFFSETS_DEG, LENGTHS_MM)[: MIN_VIEWS - 1]
    hand_eye, refined = _solve(rig, views, readings=rig[4][: MIN_VIEWS - 1])
    record = refined.offsets
    assert record.source == "refused" and f"need {MIN_VIEWS}" in record.note
    assert record.offset_deg == () and record.hand_eye_rms_px > 0.1
    np.testing.assert_array_equal(refined.base_T_camera, hand_eye.base_T_camera)


def test_a_joint_that_does_not_move_is_refused(rig):
    """Views whose readings differ only in joints 2 and 3 cannot tell the wrist's zeros
    from the board's mount."""
    robot, board, world, mount, readings = rig
    q0 = readings[0]
    still = [np.array([q0[0], q[1], q[2], q0[3], q0[4], q0[5]]) for q in readings[:12]]
    lab = LabErrors(encoder_offset_rad=np.radians(OFFSETS_DEG))
    corners = board.corners_board()
    views = []
    for q in still:
        T = world.camera_T_base @ chain_tool_pose(robot.name, q, lab) @ mount
        px = project_points(world.intrinsics.matrix, None, T, corners)
        views.append(fit_board_pose(px, np.arange(len(corners)), board, world.intrinsics))
    assert all(v.ok for v in views)
    # joints 2 and 3 turn about parallel axes: the hand-eye refuses that motion outright
    with pytest.raises(DegenerateMotion):
        _solve(rig, views, readings=still)
    # the refinement, asked directly from the true camera and mount, refuses too
    refined = refine_joint_offsets(
        still, views, board, world.intrinsics, None, robot, world.base_T_camera, mount
    )
    assert refined.offsets.source == "refused", refined.offsets
    assert "condition number" in refined.offsets.note or "uncertain" in refined.offsets.note


def test_the_residuals_are_those_of_the_model_with_the_errors(rig):
    robot, board, world, mount, readings = rig
    views = _views(rig, OFFSETS_DEG, LENGTHS_MM, noise_px=0.0)
    exact = reprojection_residuals_px(
        readings,
        views,
        board,
        world.intrinsics,
        None,
        robot,
        world.base_T_camera,
        mount,
        np.radians(OFFSETS_DEG),
        LENGTHS_MM[:6] / 1e3,
    )
    assert exact.max() < 1e-6
    nominal = reprojection_residuals_px(
        readings, views, board, world.intrinsics, None, robot, world.base_T_camera, mount
    )
    assert nominal.mean() > 1.0
    # the chain never changes the robot model it was built from
    np.testing.assert_allclose(
        robot.fk(readings[0]), chain_tool_pose(robot.name, readings[0], LabErrors.none())
    )
    assert math.isclose(KinematicChain(robot).origin_length_m(3), 0.41)
