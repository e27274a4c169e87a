"""The default segmenter on clouds it generates: table plane, clusters, workspace, box."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.geometry import invert, make_T, rotation_about, transform_points
from yoeo_robot.segmentation import SegmentationConfig, WorkspaceBox, segment_tabletop
from yoeo_robot.segmentation.cluster import euclidean_clusters, min_area_rectangle
from yoeo_robot.segmentation.plane import fit_plane_ransac
from yoeo_robot.segmentation.tabletop import (
    LABEL_TABLE,
    LABEL_VEIL,
    dominant_yaw,
    object_box_from_points,
)
from yoeo_robot.sim.world import default_world

BASE_T_CAMERA = default_world(0).base_T_camera


def _plane(rng, x, y, z, n):
    return np.column_stack([rng.uniform(*x, n), rng.uniform(*y, n), np.full(n, z)])


def _box_faces(rng, centre, size, yaw_rad, n=6000, faces=("front", "side", "top")):
    """Points on the visible faces of a box standing on z = 0 (base frame)."""
    sx, sy, sz = size
    out = []
    per = n // len(faces)
    for face in faces:
        u = rng.uniform(-0.5, 0.5, (per, 3)) * size
        if face == "front":
            u[:, 1] = -sy / 2
        elif face == "side":
            u[:, 0] = -sx / 2
        else:
            u[:, 2] = sz / 2
        u[:, 2] += sz / 2
        out.append(u)
    local = np.concatenate(out)
    return transform_points(make_T(rotation_about([0, 0, 1], yaw_rad), centre), local)


def _cloud(rng, *, noise_m=0.002, extra=()):
    table = _plane(rng, (-0.2, 1.2), (-0.8, 0.6), 0.0, 30000)
    floor = _plane(rng, (1.3, 2.5), (-1.5, 1.0), -0.75, 30000)
    wall = np.column_stack(
        [np.full(25000, 2.6), rng.uniform(-1.5, 1.0, 25000), rng.uniform(-0.75, 1.5, 25000)]
    )
    obj = _box_faces(rng, (0.6, -0.2, 0.0), (0.3, 0.2, 0.25), np.radians(30.0))
    distractor = _box_faces(rng, (1.05, 0.3, 0.0), (0.1, 0.1, 0.1), 0.0, n=900)
    base = np.concatenate([table, floor, wall, obj, distractor, *extra])
    base = base + rng.normal(0.0, noise_m, base.shape)
    camera = transform_points(invert(BASE_T_CAMERA), base)
    n_table = len(table)
    obj_slice = slice(n_table + 55000, n_table + 55000 + len(obj))
    return camera, obj_slice


def test_finds_table_object_and_box():
    rng = np.random.default_rng(0)
    points, obj = _cloud(rng)
    seg = segment_tabletop(points, BASE_T_CAMERA, SegmentationConfig(), rng=rng)
    truth = np.zeros(len(points), bool)
    truth[obj] = True
    got = np.zeros(len(points), bool)
    got[seg.object_index] = True
    assert (got & truth).sum() / truth.sum() > 0.9  # the bottom centimetre is table
    assert (got & ~truth).sum() < 0.01 * truth.sum()
    assert abs(seg.table.height_m) < 0.003 and seg.table_tilt_deg < 1.0
    assert np.all(seg.labels[:1000] == LABEL_TABLE)
    box = seg.object_box
    assert np.allclose(box.base_T_box[:2, 3], (0.6, -0.2), atol=0.01)
    assert np.allclose(sorted(box.extents[:2]), (0.2, 0.3), atol=0.012)
    assert abs(box.extents[2] - 0.25) < 0.012
    yaw = np.degrees(np.arctan2(box.base_T_box[1, 0], box.base_T_box[0, 0])) % 90.0
    assert abs(yaw - 30.0) < 2.0
    outside = [c.centre_base for c in seg.clusters if not c.in_workspace]
    assert any(np.allclose(c[:2], (1.05, 0.3), atol=0.05) for c in outside)  # the distractor


def test_an_object_is_where_its_footprint_is_not_where_its_points_crowd():
    # a deep cabinet seen from its front: the front face holds most of the points, and
    # their mean lies beyond the workspace box's edge (y < -0.3) while the cabinet's middle
    # stands inside it
    rng = np.random.default_rng(5)
    table = _plane(rng, (-0.2, 1.2), (-0.8, 0.6), 0.0, 30000)
    front = _box_faces(rng, (0.6, -0.1, 0.0), (0.4, 0.6, 0.5), 0.0, n=8000, faces=("front",))
    rest = _box_faces(rng, (0.6, -0.1, 0.0), (0.4, 0.6, 0.5), 0.0, n=1000, faces=("top",))
    cloud = np.concatenate([table, front, rest]) + rng.normal(0.0, 0.002, (39000, 3))
    assert cloud[30000:, 1].mean() < -0.3
    config = SegmentationConfig(
        workspace=WorkspaceBox(min_m=(0.2, -0.3, -0.1), max_m=(1.0, 0.5, 1.0))
    )
    seg = segment_tabletop(
        transform_points(invert(BASE_T_CAMERA), cloud), BASE_T_CAMERA, config, rng=rng
    )
    assert len(seg.object_index) > 8000
    (cluster,) = [c for c in seg.clusters if c.in_workspace]
    assert np.allclose(cluster.centre_base[:2], (0.6, -0.1), atol=0.05)


def test_no_object_in_the_workspace_names_what_is_outside():
    rng = np.random.default_rng(1)
    points, _ = _cloud(rng)
    config = SegmentationConfig(
        workspace=WorkspaceBox(min_m=(0.0, 0.3, -0.1), max_m=(0.3, 0.7, 1.0))
    )
    with pytest.raises(
        InputError, match=r"no object in the workspace box .* object\(s\) above the table"
    ) as info:
        segment_tabletop(points, BASE_T_CAMERA, config, rng=rng)
    assert "the nearest" in info.value.one_line() and info.value.exit_code == 3


def test_an_empty_table():
    rng = np.random.default_rng(2)
    table = _plane(rng, (-0.2, 1.2), (-0.8, 0.6), 0.0, 20000) + rng.normal(0, 0.002, (20000, 3))
    with pytest.raises(InputError, match="nothing stands on the table"):
        segment_tabletop(
            transform_points(invert(BASE_T_CAMERA), table), BASE_T_CAMERA, SegmentationConfig()
        )


def test_veil_points_join_no_cluster():
    rng = np.random.default_rng(3)
    # a curtain of flying points hanging off the object's front toward the camera
    curtain = np.column_stack(
        [rng.uniform(0.45, 0.6, 800), rng.uniform(-0.42, -0.35, 800), rng.uniform(0.05, 0.2, 800)]
    )
    points, _ = _cloud(rng, extra=(curtain,))
    veil = np.zeros(len(points), bool)
    veil[-800:] = True
    seg = segment_tabletop(points, BASE_T_CAMERA, SegmentationConfig(), rng=rng, veil=veil)
    assert np.all(seg.labels[veil] == LABEL_VEIL)
    assert not np.isin(seg.object_index, np.flatnonzero(veil)).any()


def test_plane_ransac_skips_walls_the_floor_and_object_tops():
    rng = np.random.default_rng(4)
    table = _plane(rng, (0.0, 1.0), (-0.5, 0.5), 0.0, 2000)
    top = _plane(rng, (0.3, 0.7), (-0.3, 0.3), 0.5, 4000)  # a cabinet top: more points
    floor = _plane(rng, (1.2, 3.0), (-2.0, 2.0), -0.75, 8000)
    wall = np.column_stack(
        [rng.uniform(0.29, 0.31, 6000), rng.uniform(-0.3, 0.3, 6000), rng.uniform(0, 0.5, 6000)]
    )
    points = np.concatenate([table, top, floor, wall])
    plane = fit_plane_ransac(points, np.array([0, 0, 1.0]), rng, height_range=(-0.1, 1.3))
    assert np.allclose(plane.normal, [0, 0, 1], atol=1e-3) and abs(plane.offset) < 1e-3
    free = fit_plane_ransac(points, np.array([0, 0, 1.0]), rng)
    assert abs(free.offset - 0.75) < 1e-3  # without the range the lowest big plane wins


def test_clusters_split_at_gaps_and_drop_small_ones():
    rng = np.random.default_rng(5)
    a = rng.uniform(0, 0.1, (3000, 3))
    b = rng.uniform(0, 0.1, (3000, 3)) + np.array([0.2, 0.0, 0.0])
    speck = rng.uniform(0, 0.005, (10, 3)) + np.array([0.5, 0.0, 0.0])
    labels = euclidean_clusters(
        np.concatenate([a, b, speck]), radius_m=0.02, voxel_m=0.01, min_points=50
    )
    assert len(set(labels[:3000])) == 1 and len(set(labels[3000:6000])) == 1
    assert labels[0] != labels[3000] and np.all(labels[6000:] == -1)


def test_rectangles_and_yaw():
    rng = np.random.default_rng(6)
    R = rotation_about([0, 0, 1], np.radians(20.0))[:2, :2]
    xy = rng.uniform(-0.5, 0.5, (2000, 2)) * [0.4, 0.2]
    centre, extents, angle = min_area_rectangle(xy @ R.T + [1.0, 2.0])
    assert np.allclose(centre, (1.0, 2.0), atol=0.01)
    assert np.allclose(sorted(extents), (0.2, 0.4), atol=0.01)
    assert abs(np.degrees(angle) % 90.0 - 20.0) < 1.0
    # an L-shaped view (two faces only) is ambiguous by area; the faces' normals are not
    faces = _box_faces(
        rng, (0.0, 0.0, 0.0), (0.8, 0.6, 0.5), np.radians(25.0), faces=("front", "side")
    )
    faces += rng.normal(0.0, 0.002, faces.shape)
    assert abs(np.degrees(dominant_yaw(faces)) % 90.0 - 25.0) < 1.5
    box = object_box_from_points(faces, 0.0)
    assert abs(np.degrees(np.arctan2(box.base_T_box[1, 0], box.base_T_box[0, 0])) % 90 - 25.0) < 1.5
