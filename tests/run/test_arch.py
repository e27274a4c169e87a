"""A bucket handle's arch fitted with the bucket as its frame: pivot line, lean, apex; and a
handle folded flat around the bucket, under its lip."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.geometry import rotation_about
from yoeo_robot.partfit.arch import ArchConfig, fit_arch, fit_folded
from yoeo_robot.parts import CLASS_IDS

MIN_POINTS = ArchConfig().min_points
PIVOT_MARGIN_M = ArchConfig().pivot_margin_m

UP = np.array([0.0, 0.0, 1.0])
CENTRE = np.array([0.5, -0.2])
RIM_Z, RADIUS = 0.27, 0.13
CAMERA = np.array([0.5, -1.2, 0.8])
"""The camera of :func:`_bucket`'s view (in -y of the bucket, looking down on it)."""


def _arch(rng, n=400, lean_deg=55.0, yaw_deg=30.0, half_width=0.145, height=0.16, drop=0.02):
    """Points on the near surface of a wire arch (an ellipse from pivot to pivot) hanging
    from level pivots ``drop`` under the rim of the bucket of :func:`_bucket`, leaning
    ``lean_deg`` from upright, its pivot line along the base's yaw ``yaw_deg``. Returns
    (points, truth dict)."""
    angles = rng.uniform(0.0, np.pi, n)
    local = np.column_stack(
        [half_width * np.cos(angles), rng.normal(0.0, 0.002, n), height * np.sin(angles)]
    )
    local += rng.normal(0.0, 0.0015, (n, 3))  # depth noise
    R = rotation_about(UP, np.radians(yaw_deg)) @ rotation_about(
        np.array([1.0, 0.0, 0.0]), np.radians(lean_deg)
    )
    pivot_mid = np.array([*CENTRE, RIM_Z - drop])
    points = local @ R.T + pivot_mid
    return points, {"axis": R[:, 0], "pivot_mid": pivot_mid, "apex": pivot_mid + R[:, 2] * height}


def _bucket(rng, n=3000, rim_points=300):
    """A bucket's body as a camera in -y sees it: the outside of its near wall, the inside of
    its far wall and the rim's ring (a cylinder of RADIUS about CENTRE, up to RIM_Z)."""
    near = rng.uniform(np.pi, 2.0 * np.pi, n // 2)
    far = rng.uniform(0.0, np.pi, n // 2)
    phi = np.concatenate([near, far])
    wall = np.column_stack(
        [
            CENTRE[0] + RADIUS * np.cos(phi),
            CENTRE[1] + RADIUS * np.sin(phi),
            rng.uniform(0.02, RIM_Z, n),
        ]
    )
    phi = rng.uniform(0.0, 2.0 * np.pi, rim_points)
    rim = np.column_stack(
        [
            CENTRE[0] + (RADIUS + 0.004) * np.cos(phi),
            CENTRE[1] + (RADIUS + 0.004) * np.sin(phi),
            RIM_Z - rng.uniform(0.0, 0.01, rim_points),
        ]
    )
    return wall, rim


def _scene(handle_pts, body, labelled_handle=()):
    """(points, handle mask, body mask): the arch labelled handle, the body as no part, and
    each of ``labelled_handle`` (body points the network gave the handle) labelled handle."""
    extra = [np.asarray(p).reshape(-1, 3) for p in labelled_handle]
    points = np.vstack([handle_pts, *extra, body])
    handle = np.zeros(len(points), bool)
    handle[: len(handle_pts) + sum(len(p) for p in extra)] = True
    return points, handle, ~handle


def _check(part, truth, apex_m=0.01, pivot_m=0.01, axis_deg=3.0):
    assert part.class_id == CLASS_IDS["hinge_handle"]
    axis = np.degrees(np.arccos(min(1.0, abs(float(part.R[:, 0] @ truth["axis"])))))
    assert axis < axis_deg
    apex = part.t + part.R[:, 2] * part.extents[2] / 2.0
    assert np.linalg.norm(apex - truth["apex"]) < apex_m
    # the joint (class prior: the box's bottom edge line) runs PIVOT_MARGIN_M under the
    # pivots, in the arch's plane
    fitted_pivots = part.joint_origin + part.R[:, 2] * PIVOT_MARGIN_M
    off = np.cross(fitted_pivots - truth["pivot_mid"], truth["axis"])
    assert np.linalg.norm(off) < pivot_m
    assert abs(abs(float(part.joint_axis @ truth["axis"])) - 1.0) < 1e-3
    assert np.allclose(part.R.T @ part.R, np.eye(3), atol=1e-9) and np.linalg.det(part.R) > 0


@pytest.mark.parametrize("lean", [-60.0, -35.0, 0.0, 40.0, 65.0])
def test_the_arch_is_recovered_at_any_lean(lean):
    rng = np.random.default_rng(int(lean) + 100)
    arch, truth = _arch(rng, lean_deg=lean)
    wall, rim = _bucket(rng)
    fit = fit_arch(*_scene(arch, np.vstack([wall, rim])))
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)
    assert fit.inliers is not None and len(fit.inliers) == fit.on_curve > 0.8 * len(arch)
    # seen from the camera, a standing arch is not taken for one folded flat
    seen = fit_arch(*_scene(arch, np.vstack([wall, rim])), camera=CAMERA)
    assert not seen.folded and np.array_equal(seen.part.t, fit.part.t)


def test_the_rim_and_wall_labelled_handle_do_not_take_the_arch():
    """The network gives the handle a long stretch of the rim's ring (more points than the
    arch, around the same axis: a flat arch along it would hold them) and a patch of the
    wall; the arch is still the one found."""
    rng = np.random.default_rng(3)
    arch, truth = _arch(rng, n=250, lean_deg=60.0)
    wall, rim = _bucket(rng, rim_points=1200)
    front_rim = rim[rim[:, 1] < CENTRE[1]]
    patch = wall[(wall[:, 1] < CENTRE[1]) & (wall[:, 2] > 0.15)][:150]
    fit = fit_arch(*_scene(arch, np.vstack([wall, rim]), [front_rim, patch]))
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)
    assert len(front_rim) > len(arch)


def test_points_above_the_rim_count_whatever_their_label():
    """The network labelled only a few of the arch's points handle: those standing above the
    rim are the handle's all the same."""
    rng = np.random.default_rng(4)
    arch, truth = _arch(rng, n=400, lean_deg=35.0)
    wall, rim = _bucket(rng)
    points = np.vstack([arch, wall, rim])
    handle = np.zeros(len(points), bool)
    handle[:20] = True  # 20 of the arch's 400 points labelled handle
    fit = fit_arch(points, handle, ~handle)
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)


def test_an_arch_with_a_leg_hidden_is_recovered():
    """One leg hidden behind the bucket: the other and the top still give the whole arch."""
    rng = np.random.default_rng(8)
    arch, truth = _arch(rng, n=800)
    along = (arch - truth["pivot_mid"]) @ truth["axis"]
    wall, rim = _bucket(rng)
    fit = fit_arch(*_scene(arch[along > -0.05], np.vstack([wall, rim])))
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)


def test_the_fit_is_repeatable():
    rng = np.random.default_rng(5)
    arch, _ = _arch(rng)
    wall, rim = _bucket(rng)
    points, handle, body = _scene(arch, np.vstack([wall, rim]))
    order = rng.permutation(len(points))
    a = fit_arch(points, handle, body)
    b = fit_arch(points, handle, body)
    c = fit_arch(points[order], handle[order], body[order])
    assert a.part is not None and c.part is not None
    assert np.array_equal(a.part.t, b.part.t)  # fixed seed
    assert np.allclose(a.part.t, c.part.t, atol=3e-3)


def test_no_arch_without_body_or_handle_points():
    rng = np.random.default_rng(9)
    arch, _ = _arch(rng)
    wall, rim = _bucket(rng)
    fit = fit_arch(*_scene(arch, wall[:20]))
    assert fit.part is None and "body points" in fit.reason
    fit = fit_arch(*_scene(arch[: MIN_POINTS - 5], np.vstack([wall, rim])))
    assert fit.part is None and "need" in fit.reason


def test_scattered_points_are_not_an_arch():
    rng = np.random.default_rng(11)
    wall, rim = _bucket(rng)
    blob = rng.normal([*CENTRE, RIM_Z - 0.05], [0.05, 0.05, 0.02], (400, 3))
    blob[:, 2] = np.minimum(blob[:, 2], RIM_Z)  # inside the bucket, none above its rim
    fit = fit_arch(*_scene(blob, np.vstack([wall, rim])))
    assert fit.part is None and fit.reason


def test_a_handle_folded_flat_on_the_rim_is_left_to_the_network():
    """A level arch lies in the rim's plane: no arch is kept."""
    rng = np.random.default_rng(10)
    arch, _ = _arch(rng, lean_deg=89.0, drop=-0.01)
    wall, rim = _bucket(rng)
    fit = fit_arch(*_scene(arch, np.vstack([wall, rim])))
    assert fit.part is None


def test_the_bundled_bucket_view_gives_its_arch():
    """The rendered sample view (depth noise, a handle leaning 27 deg, the bucket hiding the
    lower part of both legs), with its true labels: apex, pivot line and joint."""
    import json
    from importlib import resources

    from yoeo_robot.scene import read_scene

    path = resources.files("yoeo_robot") / "data" / "samples" / "bucket_handle.npz"
    scene = read_scene(str(path))
    meta = json.loads(str(np.load(str(path), allow_pickle=True)["meta"]))
    world_T_camera = np.asarray(meta["world_T_camera"], float)
    Rw, tw = world_T_camera[:3, :3], world_T_camera[:3, 3]
    points = scene.points @ Rw.T + tw
    on_object = points[:, 2] > 0.003  # the table is the world's z = 0
    points, semantic = points[on_object], scene.semantic[on_object]
    handle = semantic == CLASS_IDS["hinge_handle"]
    fit = fit_arch(points, handle, semantic == CLASS_IDS["background"])
    assert fit.part is not None, fit.reason
    apex = Rw @ (scene.part_t[0] + scene.part_R[0][:, 2] * scene.part_size[0][2] / 2) + tw
    truth = {
        "axis": Rw @ scene.joint_axis[0],
        "pivot_mid": Rw @ scene.joint_origin[0] + tw,
        "apex": apex,
    }
    _check(fit.part, truth, apex_m=0.012, pivot_m=0.02, axis_deg=3.0)
    assert fit.on_curve > 0.5 * np.count_nonzero(handle)


def _folded(rng, fold_deg, n=600, half_width=0.15, depth=0.17, drop=0.025, ears=True):
    """Points of a handle folded flat around :func:`_bucket`, as :data:`CAMERA` sees them:
    a level half ellipse ``drop`` under the rim, from the pivot on one side through the apex
    at bearing ``fold_deg`` about the bucket's axis to the other pivot; only the part on the
    camera's side of the bucket (bearings within 110 deg of the camera's), with the pivots'
    ears (small boxes on the wall). Returns (points, truth dict)."""
    fold = np.radians(fold_deg)
    rise = np.array([np.cos(fold), np.sin(fold), 0.0])
    along = np.cross(UP, rise)
    angles = rng.uniform(0.0, np.pi, n)
    pivot_mid = np.array([*CENTRE, RIM_Z - drop])
    points = (
        pivot_mid
        + np.outer(half_width * np.cos(angles), along)
        + np.outer(depth * np.sin(angles), rise)
        + rng.normal(0.0, 0.0015, (n, 3))
    )
    if ears:
        for side in (-1.0, 1.0):
            ear = np.column_stack(
                [rng.uniform(RADIUS, half_width + 0.005, 40), rng.uniform(-0.01, 0.01, 40)]
            )
            ear = (
                pivot_mid[:2]
                + side * np.outer(ear[:, 0], along[:2])
                + np.outer(ear[:, 1], rise[:2])
            )
            z = pivot_mid[2] + rng.uniform(-0.015, 0.012, 40)
            points = np.vstack([points, np.column_stack([ear, z])])
    towards = np.arctan2(CAMERA[1] - CENTRE[1], CAMERA[0] - CENTRE[0])
    bearing = np.arctan2(points[:, 1] - CENTRE[1], points[:, 0] - CENTRE[0])
    seen = np.abs((bearing - towards + np.pi) % (2.0 * np.pi) - np.pi) < np.radians(110.0)
    truth = {"axis": along, "pivot_mid": pivot_mid, "apex": pivot_mid + rise * depth}
    return points[seen], truth


@pytest.mark.parametrize("fold", [-90.0, -45.0, 0.0, -150.0, 20.0])
def test_a_handle_folded_flat_around_the_bucket_is_fitted(fold):
    """Folded toward the camera (-90 deg), beside it or away from it: the pivot line, the
    apex and the joint of the half ring under the lip, whatever the points' labels."""
    rng = np.random.default_rng(int(fold) + 300)
    ring, truth = _folded(rng, fold)
    wall, rim = _bucket(rng)
    points, handle, _ = _scene(ring, np.vstack([wall, rim]))
    handle[:] = False  # the network labelled none of it
    fit = fit_arch(points, handle, ~handle, camera=CAMERA)
    assert fit.part is not None and fit.folded, fit.reason
    _check(fit.part, truth, apex_m=0.015, pivot_m=0.012, axis_deg=6.0)
    # its box: x along the pivots, z toward the apex, level
    assert abs(fit.part.R[2, 2]) < 1e-9 and abs(fit.part.R[2, 0]) < 1e-9
    assert fit.on_curve > 0.7 * len(ring)
    # without the camera the arc's ends cannot tell the pivot from where it passes behind
    assert not fit_arch(points, handle, ~handle).folded


def test_no_folded_handle_on_a_rectangular_container_or_on_two_legs():
    rng = np.random.default_rng(12)
    ring, _ = _folded(rng, -60.0)
    # a basket's body: a rectangle's walls up to its rim, no circle to hang a ring about
    side = rng.uniform(-1.0, 1.0, 3000)
    edge = rng.integers(0, 4, 3000)
    half = np.array([RADIUS, 0.6 * RADIUS])
    xy = (
        np.where(
            (edge < 2)[:, None],
            np.column_stack([np.where(edge == 0, -1.0, 1.0), side]),
            np.column_stack([side, np.where(edge == 2, -1.0, 1.0)]),
        )
        * half
        + CENTRE
    )
    basket = np.column_stack([xy, rng.uniform(0.02, RIM_Z, 3000)])
    points = np.vstack([ring, basket])
    fit = fit_folded(points, np.ones(len(points), bool), CAMERA)
    assert fit.part is None and "round" in fit.reason
    # points outside a round rim on two short runs (a standing arch's legs under the lip)
    wall, rim = _bucket(rng)
    across = (ring[:, :2] - CENTRE) @ np.array([np.cos(-0.5), np.sin(-0.5)])
    legs = ring[np.abs(across) < 0.02]
    points = np.vstack([legs, wall, rim])
    fit = fit_folded(points, np.ones(len(points), bool), CAMERA)
    assert fit.part is None and "arc" in fit.reason


def test_stray_points_across_the_bucket_do_not_stretch_the_folded_arc():
    """A few points outside the rim at the ring's height on the far side (noise, a table
    edge): the arc is still the ring's own, its pivot at the ring's end."""
    rng = np.random.default_rng(13)
    ring, truth = _folded(rng, -60.0)
    wall, rim = _bucket(rng)
    far = np.radians(rng.uniform(100.0, 115.0, 8))
    stray = np.column_stack(
        [CENTRE[0] + 0.16 * np.cos(far), CENTRE[1] + 0.16 * np.sin(far), np.full(8, RIM_Z - 0.025)]
    )
    points, _, _ = _scene(np.vstack([ring, stray]), np.vstack([wall, rim]))
    fit = fit_arch(points, np.zeros(len(points), bool), np.ones(len(points), bool), camera=CAMERA)
    assert fit.part is not None and fit.folded, fit.reason
    _check(fit.part, truth, apex_m=0.015, pivot_m=0.012, axis_deg=6.0)


def test_a_bail_reaching_far_out_of_a_small_bucket_is_fitted_folded():
    """Folded round a small bucket's lip, a bail reaches out 1.4 times its half-width from its
    pivot line (more than a standing arch's aspect allows): still a handle's size."""
    rng = np.random.default_rng(14)
    ring, truth = _folded(rng, -70.0, half_width=0.14, depth=0.196)
    wall, rim = _bucket(rng)
    points = np.vstack([ring, wall, rim])
    fit = fit_arch(points, np.zeros(len(points), bool), np.ones(len(points), bool), camera=CAMERA)
    assert fit.part is not None and fit.folded, fit.reason
    _check(fit.part, truth, apex_m=0.015, pivot_m=0.012, axis_deg=6.0)
