"""A bucket handle's arch fitted to its labelled points: plane, pivot line, apex."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import CLASS_IDS
from yoeo_robot.run.arch import fit_arch

UP = np.array([0.0, 0.0, 1.0])


def _leaning_arch(rng, n=500, lean_deg=55.0, yaw_deg=30.0, half_width=0.15, height=0.17):
    """Points on the near surface of a wire arch (an ellipse from pivot to pivot) hanging
    from level pivots at z = 0.25 around (0.5, -0.2), leaning ``lean_deg`` from upright;
    the pivot line along the base's yaw ``yaw_deg``. Returns (points, truth dict)."""
    angles = rng.uniform(0.0, np.pi, n)
    local = np.column_stack(
        [half_width * np.cos(angles), rng.normal(0.0, 0.002, n), height * np.sin(angles)]
    )
    local += rng.normal(0.0, 0.0015, (n, 3))  # depth noise
    R = rotation_about(UP, np.radians(yaw_deg)) @ rotation_about(
        np.array([1.0, 0.0, 0.0]), np.radians(lean_deg)
    )
    pivot_mid = np.array([0.5, -0.2, 0.25])
    points = local @ R.T + pivot_mid
    apex = pivot_mid + R[:, 2] * height
    return points, {"axis": R[:, 0], "pivot_mid": pivot_mid, "apex": apex}


def _check(part, truth, apex_m=0.01, pivot_m=0.01, axis_deg=2.0):
    assert part.class_id == CLASS_IDS["hinge_handle"]
    axis = np.degrees(np.arccos(min(1.0, abs(float(part.R[:, 0] @ truth["axis"])))))
    assert axis < axis_deg
    apex = part.t + part.R[:, 2] * part.extents[2] / 2.0
    assert np.linalg.norm(apex - truth["apex"]) < apex_m
    # the joint (class prior: the box's bottom edge line) runs through the pivots
    off = np.cross(part.joint_origin - truth["pivot_mid"], truth["axis"])
    assert np.linalg.norm(off) < pivot_m
    assert abs(abs(float(part.joint_axis @ truth["axis"])) - 1.0) < 1e-3
    assert np.allclose(part.R.T @ part.R, np.eye(3), atol=1e-9) and np.linalg.det(part.R) > 0


@pytest.mark.parametrize("lean", [-60.0, -20.0, 0.0, 45.0, 65.0])
def test_the_arch_is_recovered_at_any_lean(lean):
    rng = np.random.default_rng(int(lean) + 100)
    points, truth = _leaning_arch(rng, lean_deg=lean)
    fit = fit_arch(points, UP)
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)
    assert fit.inliers is not None and len(fit.inliers) == fit.on_curve > 0.8 * len(points)


def test_the_arch_is_recovered_among_rim_and_wall_points():
    """The network gives the handle some of the bucket's points too: rim points (a level
    circle) and wall points (a vertical cylinder) stand off the arch's plane."""
    rng = np.random.default_rng(3)
    points, truth = _leaning_arch(rng, n=400)
    phi = rng.uniform(0.0, 2.0 * np.pi, 120)
    rim = np.column_stack([0.5 + 0.13 * np.cos(phi), -0.2 + 0.13 * np.sin(phi), np.full(120, 0.27)])
    phi = rng.uniform(-1.0, 1.0, 80)
    wall = np.column_stack(
        [0.5 + 0.12 * np.cos(phi), -0.2 + 0.12 * np.sin(phi), rng.uniform(0.12, 0.26, 80)]
    )
    fit = fit_arch(np.vstack([points, rim, wall]), UP)
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)


def test_the_network_pose_is_not_needed_and_the_fit_is_repeatable():
    rng = np.random.default_rng(5)
    points, _ = _leaning_arch(rng)
    a = fit_arch(points, UP)
    b = fit_arch(points[rng.permutation(len(points))], UP)
    assert a.part is not None and b.part is not None
    assert np.allclose(a.part.t, b.part.t, atol=2e-3)  # fixed seed: the same arch either way


def test_an_arch_seen_without_its_legs_is_not_fitted():
    """Only the top of the arch: its pivots (the joint) are not shown by the points."""
    rng = np.random.default_rng(8)
    points, _ = _leaning_arch(rng, n=800)
    along = (points - [0.5, -0.2, 0.25]) @ _leaning_arch(rng, n=3)[1]["axis"]
    top = points[np.abs(along) < 0.07]  # the middle of the arch only
    fit = fit_arch(top, UP)
    assert fit.part is None and fit.reason
    # one leg hidden behind the bucket: the other and the top still give the whole arch
    points, truth = _leaning_arch(rng, n=800)
    along = (points - truth["pivot_mid"]) @ truth["axis"]
    fit = fit_arch(points[along > -0.05], UP)
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)


def test_an_arch_seen_down_to_half_its_height_is_fitted_as_short():
    """Both legs hidden below half the arch's height (behind the bucket, in its ears): no
    plane holds a plainly seen arch, and the top's curve stands for it, apex right, its
    pivots not above the true ones (a swing about them sweeps at least the angle asked)."""
    from yoeo_robot.run.arch import SHORT_MIN_POINTS, SHORT_SPAN

    rng = np.random.default_rng(12)
    points, truth = _leaning_arch(rng, n=900, lean_deg=40.0)
    rise = (points - truth["pivot_mid"]) @ (truth["apex"] - truth["pivot_mid"]) / 0.17**2
    upper = points[rise > 0.42]  # the curve spans 0.58 of the arch's height
    fit = fit_arch(upper, UP)
    assert fit.part is not None and fit.short, fit.reason
    assert "span" in fit.reason and SHORT_SPAN < 0.58
    apex = fit.part.t + fit.part.R[:, 2] * fit.part.extents[2] / 2.0
    assert np.linalg.norm(apex - truth["apex"]) < 0.01
    assert float(fit.part.joint_origin[2]) < float(truth["pivot_mid"][2]) + 0.01
    # the whole arch, had it been seen, is no short fit; too few points on the top are none
    assert not fit_arch(points, UP).short
    few = upper[rng.choice(len(upper), SHORT_MIN_POINTS - 10, replace=False)]
    assert fit_arch(few, UP).part is None


def test_scattered_or_too_few_points_are_not_an_arch():
    rng = np.random.default_rng(9)
    blob = rng.normal([0.5, -0.2, 0.3], 0.05, (400, 3))
    fit = fit_arch(blob, UP)
    assert fit.part is None and fit.reason
    points, _ = _leaning_arch(rng, n=30)
    fit = fit_arch(points, UP)
    assert fit.part is None and "need" in fit.reason


def test_a_handle_folded_flat_on_the_rim_is_left_to_the_network():
    """A level arch lies in the rim's plane: its plane is not told from the rim's."""
    rng = np.random.default_rng(10)
    points, _ = _leaning_arch(rng, lean_deg=88.0)
    fit = fit_arch(points, UP)
    assert fit.part is None


def test_the_bundled_bucket_view_gives_its_arch():
    """The rendered sample view (depth noise, a handle leaning 27 deg, the bucket hiding the
    lower part of both legs): apex and pivot line from the labelled points. The ellipse
    through an arch seen without its legs' ends comes out a little tall (its pivots low), so
    the swing about it reaches at least the angle asked for."""
    import json
    from importlib import resources

    from yoeo_robot.scene import read_scene

    path = resources.files("yoeo_robot") / "data" / "samples" / "bucket_handle.npz"
    scene = read_scene(str(path))
    meta = json.loads(str(np.load(str(path), allow_pickle=True)["meta"]))
    world_T_camera = np.asarray(meta["world_T_camera"], float)
    Rw, tw = world_T_camera[:3, :3], world_T_camera[:3, 3]
    points = scene.points[scene.semantic == CLASS_IDS["hinge_handle"]] @ Rw.T + tw
    fit = fit_arch(points, UP)
    assert fit.part is not None, fit.reason
    apex = Rw @ (scene.part_t[0] + scene.part_R[0][:, 2] * scene.part_size[0][2] / 2) + tw
    truth = {
        "axis": Rw @ scene.joint_axis[0],
        "pivot_mid": Rw @ scene.joint_origin[0] + tw,
        "apex": apex,
    }
    _check(fit.part, truth, apex_m=0.012, pivot_m=0.04, axis_deg=2.0)
    height = float(scene.part_size[0][2])
    assert height <= fit.part.extents[2] <= 1.2 * height


def test_points_in_a_plane_on_no_curve_are_declined_not_a_crash():
    """Sparse points spread over an upright sheet: a plane, but no curve holds any of them
    (the refit would have none to work on)."""
    rng = np.random.default_rng(2)
    sheet = np.column_stack(
        [rng.uniform(0.0, 2.0, 45), np.full(45, -0.2), rng.uniform(0.0, 2.0, 45)]
    )
    fit = fit_arch(sheet, UP)
    assert fit.part is None and fit.reason


def test_the_arch_is_found_when_a_wall_patch_holds_more_points():
    """The network gives the handle a patch of the bucket's wall with more points than the
    arch: the plane through most points is the patch's, with no curve on it; the next
    distinct plane is the arch's."""
    rng = np.random.default_rng(14)
    points, truth = _leaning_arch(rng, n=300, lean_deg=40.0)
    patch = np.column_stack(
        [rng.uniform(0.60, 0.75, 600), rng.uniform(-0.40, -0.30, 600), rng.uniform(0.1, 0.2, 600)]
    )
    patch[:, 1] = -0.35 + 0.5 * (patch[:, 0] - 0.6)  # an upright plane, off the arch's
    both = np.vstack([points, patch])
    assert fit_arch(both, UP, planes=1).part is None
    fit = fit_arch(both, UP)
    assert fit.part is not None, fit.reason
    _check(fit.part, truth)
