"""The arm's own points are found from its pose and the robot model."""

from __future__ import annotations

import numpy as np

from yoeo_robot.geometry import invert, transform_points
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.segmentation.self_filter import arm_point_mask


def test_points_on_the_arm_are_masked_and_others_kept():
    robot = load_robot("j2n6s300")
    q = robot.home_q
    placements = robot.collision_placements(q)
    geometries = robot.collision_model.geometryObjects
    on_arm = []
    for go, T in zip(geometries, placements, strict=True):
        r = float(go.geometry.radius)
        # a point on the cylinder's surface, halfway along it (geometry frame: z the axis)
        on_arm.append(T[:3, :3] @ np.array([r, 0.0, 0.0]) + T[:3, 3])
    on_arm = np.array(on_arm)
    away = np.array([[0.6, -0.3, 0.05], [0.5, 0.4, 0.3], [1.0, 0.0, 0.5]])
    base_T_camera = np.eye(4)
    base_T_camera[:3, 3] = [0.1, -1.3, 0.85]
    camera = transform_points(invert(base_T_camera), np.vstack([on_arm, away]))
    mask = arm_point_mask(camera, base_T_camera, robot, q, margin_m=0.02)
    assert mask[: len(on_arm)].all()
    assert not mask[len(on_arm) :].any()
    # the arm moved elsewhere: the same points are no longer its own
    moved = robot.home_q + np.radians([90.0, 0, 0, 0, 0, 0])
    assert not arm_point_mask(camera, base_T_camera, robot, moved, 0.02)[1:].all()


def test_the_margin_widens_the_arm():
    robot = load_robot("j2n6s300")
    q = robot.home_q
    go = robot.collision_model.geometryObjects[2]
    T = robot.collision_placements(q)[2]
    r = float(go.geometry.radius)
    point = (T[:3, :3] @ np.array([r + 0.03, 0.0, 0.0]) + T[:3, 3])[None]
    assert not arm_point_mask(point, np.eye(4), robot, q, margin_m=0.01)[0]
    assert arm_point_mask(point, np.eye(4), robot, q, margin_m=0.05)[0]
    assert arm_point_mask(np.zeros((0, 3)), np.eye(4), robot, q).shape == (0,)
