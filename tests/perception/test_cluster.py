"""Clustering of offset-shifted points: touching parts split, small parts keep small radii."""

from __future__ import annotations

import numpy as np

from yoeo_robot.parts import PartClass
from yoeo_robot.perception.cluster import ClusterParams, cluster_by_class, cluster_points
from yoeo_robot.perception.postprocess import PostprocessConfig


def drawer_fronts(rng: np.random.Generator, per_drawer: int = 400):
    """Two 0.40 x 0.15 m drawer fronts touching along a horizontal seam, 1 m away."""
    points, owner, centres = [], [], []
    for k, y_centre in enumerate((-0.075, 0.075)):
        front = np.column_stack(
            [
                rng.uniform(-0.2, 0.2, per_drawer),
                y_centre + rng.uniform(-0.075, 0.075, per_drawer),
                np.full(per_drawer, 1.0),
            ]
        )
        points.append(front)
        owner.append(np.full(per_drawer, k))
        centres.append(np.array([0.0, y_centre, 1.2]))  # box centre 0.2 m behind the front
    return np.concatenate(points), np.concatenate(owner), np.array(centres)


def test_two_touching_drawers_are_separated_by_their_votes(rng):
    points, owner, centres = drawer_fronts(rng)
    offsets = centres[owner] - points + rng.normal(0.0, 0.01, points.shape)
    # a thin trail of confused votes on the seam, pointing between the two centres
    seam = np.flatnonzero(np.abs(points[:, 1]) < 0.004)[:12]
    lam = rng.uniform(0.2, 0.8, len(seam))[:, None]
    offsets[seam] = (centres[0] * (1 - lam) + centres[1] * lam) - points[seam]

    params = PostprocessConfig().cluster_params(int(PartClass.slider_drawer))
    clusters = cluster_points(
        points + offsets,
        radius_m=params.radius_m,
        min_points=params.min_points,
        core_points=params.core_points,
    )
    assert len(clusters) == 2
    for index in clusters:
        majority = np.bincount(owner[index]).argmax()
        assert np.mean(owner[index] == majority) > 0.98
        assert len(index) > 0.95 * np.count_nonzero(owner == majority)
    assert {np.bincount(owner[c]).argmax() for c in clusters} == {0, 1}

    # without the votes the two fronts are one connected surface
    raw = cluster_points(
        points, radius_m=params.radius_m, min_points=params.min_points, core_points=1
    )
    assert len(raw) == 1


def test_small_parts_use_small_radii(rng):
    # two knobs 7 cm apart (a row of knobs on a stove's front): the knob radius keeps them
    # apart, a radius larger than their spacing merges them
    centres = np.array([[0.0, 0.0, 0.8], [0.07, 0.0, 0.8]])
    owner = np.repeat([0, 1], 20)
    shifted = centres[owner] + rng.normal(0.0, 0.002, (40, 3))
    config = PostprocessConfig()
    knob = config.cluster_params(int(PartClass.hinge_knob))
    drawer = config.cluster_params(int(PartClass.slider_drawer))
    assert knob.radius_m <= drawer.radius_m
    kw = {"min_points": knob.min_points, "core_points": knob.core_points}
    assert len(cluster_points(shifted, radius_m=knob.radius_m, **kw)) == 2
    assert len(cluster_points(shifted, radius_m=0.1, **kw)) == 1


def test_min_points_and_noise(rng):
    blob = rng.normal(0.0, 0.003, (50, 3))
    stray = rng.uniform(1.0, 2.0, (5, 3))  # isolated points: noise, not clusters
    clusters = cluster_points(np.vstack([blob, stray]), radius_m=0.02, min_points=10)
    assert len(clusters) == 1 and np.array_equal(clusters[0], np.arange(50))
    assert cluster_points(blob[:5], radius_m=0.02, min_points=10) == []
    assert cluster_points(np.zeros((0, 3)), radius_m=0.02, min_points=1) == []


def test_cluster_by_class_skips_background_and_low_scores(rng):
    points = rng.normal(0.0, 0.003, (90, 3)) + np.array([0.0, 0.0, 1.0])
    offsets = np.zeros_like(points)
    sem = np.repeat([0, int(PartClass.slider_button), int(PartClass.hinge_knob)], 30)
    score = np.ones(90)
    score[60:] = 0.2
    params = ClusterParams(radius_m=0.02, min_points=5, core_points=3)
    clusters = cluster_by_class(points, offsets, sem, lambda _c: params)
    assert sorted(c.class_id for c in clusters) == [3, 8]
    clusters = cluster_by_class(
        points, offsets, sem, lambda _c: params, sem_score=score, min_score=0.5
    )
    assert [c.class_id for c in clusters] == [3]
    assert np.array_equal(clusters[0].index, np.arange(30, 60))
    assert np.allclose(clusters[0].centre, points[30:60].mean(axis=0))
