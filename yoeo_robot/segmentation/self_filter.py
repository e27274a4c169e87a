"""The arm's own points: which points of a view lie on the robot arm itself.

A tripod camera that sees the object often sees the arm too (at home it stands beside the
table, in front of the object when it reaches). Points on the arm must not join the object's
cluster: they would stretch the object's box over the arm (and the planner then finds the
arm's start pose inside the object). The arm's pose at the capture is known (its measured
joint angles, the robot model, the hand-eye calibration), so its points are found
geometrically, as robot self-filters do: a point is the arm's when it lies within a margin of
one of the robot model's collision cylinders.

Frames: the cloud in the camera frame, ``base_T_camera`` from the calibration, the robot
model's collision geometry in the base frame at ``q``.
"""

from __future__ import annotations

import numpy as np

from yoeo_robot.geometry import transform_points

__all__ = ["DEFAULT_MARGIN_M", "arm_point_mask"]

DEFAULT_MARGIN_M = 0.04
"""How far outside the model's cylinders a point still counts as the arm's [m]: the arm's
absolute accuracy (about 1.5 cm, Kinova's figure), a calibration's error (a few mm) and the
open fingers, which reach past the hand's cylinder."""


def arm_point_mask(
    points_camera: np.ndarray,
    base_T_camera: np.ndarray,
    robot,
    q: np.ndarray,
    margin_m: float = DEFAULT_MARGIN_M,
) -> np.ndarray:
    """(N,) bool: the points (camera frame [m]) within ``margin_m`` of the arm's collision
    cylinders at joint angles ``q`` [rad] (``robot``: a
    :class:`~yoeo_robot.planning.robot.RobotModel`)."""
    points = np.asarray(points_camera, dtype=float).reshape(-1, 3)
    mask = np.zeros(len(points), dtype=bool)
    if len(points) == 0:
        return mask
    base = transform_points(np.asarray(base_T_camera, dtype=float), points)
    geometries = robot.collision_model.geometryObjects
    for go, T in zip(geometries, robot.collision_placements(q), strict=True):
        shape = go.geometry
        radius = float(getattr(shape, "radius", 0.0)) + margin_m
        half = float(getattr(shape, "halfLength", 0.0)) + margin_m
        # a quick bounding sphere first: most points are far from every link
        reach = float(np.hypot(radius, half))
        near = np.linalg.norm(base - T[:3, 3], axis=1) <= reach
        if not near.any():
            continue
        local = (base[near] - T[:3, 3]) @ T[:3, :3]  # geometry frame: z along the axis
        inside = (np.hypot(local[:, 0], local[:, 1]) <= radius) & (np.abs(local[:, 2]) <= half)
        mask[np.flatnonzero(near)[inside]] = True
    return mask
