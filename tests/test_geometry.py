"""SE(3) helpers."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.geometry import (
    angle_between_rad,
    box_half_extents,
    dominant_plane,
    first_outside_box,
    invert,
    make_T,
    rotation_about,
    rotation_angle_rad,
    transform_points,
)


@pytest.mark.parametrize("angle", [0.0, 1e-7, 0.3, np.pi / 2, np.pi - 1e-6, np.pi])
def test_rotation_angle_precise(angle):
    R = rotation_about(np.array([1.0, 2.0, -0.5]), angle)
    assert rotation_angle_rad(R) == pytest.approx(angle, abs=1e-9)


def test_identity_float32_reads_zero():
    R = np.eye(3, dtype=np.float32)
    assert rotation_angle_rad(R) == 0.0


def test_invert_and_transform(rng):
    T = make_T(rotation_about(rng.normal(size=3), 0.7), rng.normal(size=3))
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, pts)), pts)
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)


def test_angle_between():
    assert angle_between_rad([1, 0, 0], [0, 1, 0]) == pytest.approx(np.pi / 2)
    assert angle_between_rad([1, 0, 0], [1, 1e-9, 0]) == pytest.approx(1e-9, rel=1e-6)
    assert angle_between_rad([1, 0, 0], [-1, 0, 0]) == pytest.approx(np.pi)


def test_first_outside_box_names_the_first_point_and_face():
    lo, hi = np.array([-0.85, -0.85, 0.0]), np.array([0.85, 0.85, 1.15])
    inside = np.array([[0.3, 0.0, 0.5], [0.0, 0.0, 0.0]])
    assert first_outside_box(inside, lo, hi) is None
    points = np.vstack([inside, [[0.0, 0.0, -0.001], [0.9, 0.0, 0.5]]])
    assert first_outside_box(points, lo, hi) == (2, "z = -0.001 m < 0.000 m")
    assert first_outside_box(points, lo, hi, tol=0.01) == (3, "x = 0.900 m > 0.850 m")


def test_plane_hypotheses_lie_on_the_plane_of_their_triples_and_skip_degenerate_ones():
    from yoeo_robot.geometry import plane_hypotheses

    rng = np.random.default_rng(0)
    flat = np.column_stack([rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), np.full(50, 0.3)])
    normals, anchors = plane_hypotheses(flat, rng, 40)
    assert len(normals) > 30  # a few triples repeat a point and are dropped
    assert np.allclose(np.abs(normals[:, 2]), 1.0) and np.allclose(anchors[:, 2], 0.3)
    same = np.zeros((5, 3))
    normals, anchors = plane_hypotheses(same, rng, 10)
    assert normals.shape == (0, 3) and anchors.shape == (0, 3)


def test_dominant_plane_takes_the_plane_holding_most_points():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.uniform(-0.3, 0.3, (700, 2)), np.zeros(700)])
    strip = np.column_stack(
        [rng.uniform(-0.3, 0.3, 200), np.full(200, 0.1), rng.uniform(0.02, 0.3, 200)]
    )
    points = np.concatenate([plane, strip]) @ rotation_about([1, 1, 0], 0.4).T
    mask = dominant_plane(points, rng, 100, 0.005, 300)
    assert mask.shape == (900,) and np.all(mask[:700]) and not np.any(mask[700:])
    assert dominant_plane(np.zeros((30, 3)), rng, 10, 0.005, 300) is None  # all degenerate


def test_box_half_extents_reads_a_face_seen_alone_at_its_median():
    rng = np.random.default_rng(3)
    # a drawer's front at z = +0.2 (1 cm of noise), seen alone; its full width and height
    front = np.column_stack(
        [rng.uniform(-0.3, 0.3, 500), rng.uniform(-0.1, 0.1, 500), 0.2 + rng.normal(0, 0.01, 500)]
    )
    quantile = box_half_extents(front, 0.99)
    assert quantile[2] > 0.22  # the quantile adds the noise to the face's distance
    faced = box_half_extents(front, 0.99, one_sided=0.9)
    assert faced[2] == pytest.approx(0.2, abs=0.002)
    np.testing.assert_allclose(faced[:2], quantile[:2])  # the other axes keep the quantile
    # points on both sides of the centre along z (an open drawer's sides): the quantile
    sides = front.copy()
    sides[:250, 2] = rng.uniform(-0.2, 0.2, 250)
    np.testing.assert_allclose(box_half_extents(sides, 0.99, 0.9), box_half_extents(sides, 0.99))
