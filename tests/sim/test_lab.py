"""A lab's errors: drawn deterministically, off by default, and applied where a lab has them.

The exact world stays exactly today's (MJCF text, renders, board images); with errors the
arm's true tool pose (kinematic chain and MuJoCo alike) moves by millimetres, the renders use
the true intrinsics and depth scale while reporting the nominal ones.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from yoeo_robot.geometry import rotation_angle_rad
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.sim.lab import (
    LabErrors,
    LabErrorSpec,
    chain_tool_pose,
    draw_lab_errors,
    true_tool_pose,
)
from yoeo_robot.sim.physics.config import ObjectPhysics
from yoeo_robot.sim.physics.mjcf import build_mjcf
from yoeo_robot.sim.physics.world import PhysicsWorld
from yoeo_robot.sim.world import TableSpec, default_world, render_board_image

ROBOT = "j2n6s300"


def _random_q(robot, n: int, seed: int) -> np.ndarray:
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, 6))


# ---------------------------------------------------------------------------- the spec


def test_spec_defaults_are_on_zero_is_off_and_every_field_is_described():
    spec = LabErrorSpec()
    assert spec.encoder_offset_deg == pytest.approx(0.2)
    assert spec.focal_percent == pytest.approx(0.5) and spec.principal_point_px == 2.0
    assert all(getattr(LabErrorSpec.zero(), name) == 0.0 for name in LabErrorSpec.model_fields)
    assert all(f.description for f in LabErrorSpec.model_fields.values())
    with pytest.raises(ValidationError):
        LabErrorSpec(encoder_offset_dg=0.1)  # a typo is an error, not ignored
    with pytest.raises(ValidationError):
        LabErrorSpec(link_length_mm=-1.0)
    with pytest.raises(ValidationError):
        spec.focal_percent = 1.0  # frozen: a config section does not change under a run


def test_draws_are_deterministic_per_seed_and_leave_the_world_alone():
    a, b = draw_lab_errors(LabErrorSpec(), 4), draw_lab_errors(LabErrorSpec(), 4)
    np.testing.assert_array_equal(a.encoder_offset_rad, b.encoder_offset_rad)
    assert a.describe() == b.describe()
    c = draw_lab_errors(LabErrorSpec(), 5)
    assert not np.allclose(a.encoder_offset_rad, c.encoder_offset_rad)
    # about the spec's spread (six joints, one seed: a loose check that the units are right)
    offsets = np.concatenate(
        [draw_lab_errors(LabErrorSpec(), s).encoder_offset_rad for s in range(40)]
    )
    assert 0.15 < math.degrees(float(np.std(offsets))) < 0.25
    assert a.link_length_delta_m[0] == 0.0  # joint 1's origin has no length
    # the world's own draws do not change when the lab is switched on
    exact, lab = default_world(4), default_world(4, lab=LabErrorSpec())
    np.testing.assert_array_equal(exact.base_T_camera, lab.base_T_camera)
    np.testing.assert_array_equal(exact.board_mount_error, lab.board_mount_error)
    assert lab.intrinsics == exact.intrinsics  # the nominal camera stays what is reported
    assert lab.true_intrinsics != exact.intrinsics
    assert lab.describe()["lab_errors"] == lab.lab.describe()
    assert exact.describe()["lab_errors"] is None and exact.lab.is_none


def test_a_zero_spec_draws_an_exact_lab():
    lab = draw_lab_errors(LabErrorSpec.zero(), 3)
    assert lab.is_none and not lab.has_kinematic_errors
    assert LabErrors.none().is_none


def test_true_depth_intrinsics_carry_the_colour_errors():
    world = default_world(2, lab=LabErrorSpec())
    colour, depth = world.true_intrinsics, world.true_depth_intrinsics
    nominal_c, nominal_d = world.intrinsics, world.depth_intrinsics
    assert colour.fx / nominal_c.fx == pytest.approx(depth.fx / nominal_d.fx, rel=1e-12)
    assert colour.cy - nominal_c.cy == pytest.approx(2.0 * (depth.cy - nominal_d.cy))


def test_object_physics_takes_the_drawn_factors():
    lab = draw_lab_errors(LabErrorSpec(), 1)
    base = ObjectPhysics()
    out = lab.object_physics(base)
    assert out.density_kg_m3 == pytest.approx(base.density_kg_m3 * lab.object_mass_factor)
    assert out.friction[0] == pytest.approx(base.friction[0] * lab.friction_factor)
    assert out.prismatic_frictionloss == pytest.approx(
        base.prismatic_frictionloss * lab.joint_stiction_factor
    )
    assert 0.8 <= lab.object_mass_factor <= 1.2 and lab.object_mass_factor != 1.0


# ---------------------------------------------------------------------------- kinematics


@pytest.mark.parametrize("name", ["j2n6s300", "j2s6s300", "j2s6s200"])
def test_the_exact_chain_is_pinocchios_fk(name):
    robot = load_robot(name)
    for q in _random_q(robot, 20, 1):
        np.testing.assert_allclose(
            chain_tool_pose(name, q, LabErrors.none()), robot.fk(q), atol=1e-9
        )


def test_the_exact_lab_builds_todays_mjcf():
    assert build_mjcf(ROBOT, table=TableSpec(), lab=LabErrors.none()).xml == (
        build_mjcf(ROBOT, table=TableSpec()).xml
    )


def test_an_encoder_offset_turns_the_link_by_it():
    offset = math.radians(0.3)
    lab = LabErrors(encoder_offset_rad=np.array([0, 0, 0, 0, 0, offset]))
    robot = load_robot(ROBOT)
    q = robot.home_q
    nominal, true = robot.fk(q), true_tool_pose(ROBOT, q, lab)
    # the last joint's axis is the tool's: the tool turns by the offset about it, in place
    assert rotation_angle_rad(nominal[:3, :3].T @ true[:3, :3]) == pytest.approx(offset)
    np.testing.assert_allclose(true[:3, 3], nominal[:3, 3], atol=1e-9)
    # the same as the encoders reading q + offset on the exact arm
    np.testing.assert_allclose(true, robot.fk(q + lab.encoder_offset_rad), atol=1e-12)


def test_physics_arm_with_errors_is_where_the_chain_says_mm_from_the_model():
    robot = load_robot(ROBOT)
    lab = draw_lab_errors(LabErrorSpec(), 7)
    world = PhysicsWorld.build(ROBOT, table=TableSpec(), lab=lab, arm_q=robot.home_q)
    np.testing.assert_allclose(world.arm_q, robot.home_q, atol=1e-12)  # readings: encoders
    worst_mm = 0.0
    for q in _random_q(robot, 8, 2):
        world.reset_arm(q)
        true = world.tool_pose()
        np.testing.assert_allclose(true, true_tool_pose(ROBOT, q, lab), atol=1e-9)
        moved_mm = 1e3 * float(np.linalg.norm(true[:3, 3] - robot.fk(q)[:3, 3]))
        # first order: each offset swings the tool about its joint, each delta adds itself
        link = robot.link_poses(q)
        tool = robot.fk(q)[:3, 3]
        joints = [link[f"link_{i}"][:3, 3] for i in range(1, 7)]
        bound_mm = 1e3 * (
            sum(
                abs(o) * float(np.linalg.norm(tool - p))
                for o, p in zip(lab.encoder_offset_rad, joints, strict=True)
            )
            + float(np.abs(lab.link_length_delta_m).sum())
        )
        assert 0.05 < moved_mm <= 1.05 * bound_mm + 1e-3, (moved_mm, bound_mm)
        worst_mm = max(worst_mm, moved_mm)
    assert worst_mm < 15.0  # millimetres, not centimetres


# ---------------------------------------------------------------------------- renders


@pytest.fixture(scope="module")
def board():
    from yoeo_robot.calibration.board import load_board

    return load_board("board")


def test_board_images_exact_with_a_zero_lab_and_moved_with_errors(board):
    robot = load_robot(ROBOT)
    q = robot.home_q
    exact = default_world(0)
    zero = default_world(0, lab=LabErrorSpec.zero())
    lab = default_world(0, lab=LabErrorSpec(board_blur_px=0.0, board_noise_dn=0.0))
    img_exact, K = render_board_image(exact, q, board, np.random.default_rng(1))
    img_zero, _ = render_board_image(zero, q, board, np.random.default_rng(1))
    img_lab, K_lab = render_board_image(lab, q, board, np.random.default_rng(1))
    np.testing.assert_array_equal(img_exact, img_zero)
    assert K_lab == K == exact.intrinsics  # the camera reports the nominal intrinsics
    assert np.mean(np.abs(img_lab.astype(int) - img_exact.astype(int))) > 0.5
    # a given tool pose is drawn as is
    T = true_tool_pose(ROBOT, q, lab.lab)
    img_pose, _ = render_board_image(lab, None, board, np.random.default_rng(1), base_T_tool=T)
    np.testing.assert_array_equal(img_pose, img_lab)


def test_depth_views_use_the_true_camera_and_report_the_nominal(board):
    from yoeo_robot.sim.world import place_object, render_object_view
    from yoeo_robot.synth.noise import DepthNoise

    spec = LabErrorSpec(depth_scale_percent=3.0)  # large, to see it against the noise-free view
    exact = default_world(1)
    lab = default_world(1, lab=spec)
    placed = place_object(exact, "cabinet", np.random.default_rng(2))
    views = {}
    for name, world in (("exact", exact), ("zero", default_world(1, lab=LabErrorSpec.zero()))):
        views[name] = render_object_view(
            world, placed, np.random.default_rng(3), n_points=512, noise=DepthNoise.none()
        )
    np.testing.assert_array_equal(views["exact"][1].depth_m, views["zero"][1].depth_m)
    np.testing.assert_array_equal(views["exact"][0].points, views["zero"][0].points)
    _, frame = render_object_view(
        lab, placed, np.random.default_rng(3), n_points=512, noise=DepthNoise.none()
    )
    assert frame.intrinsics == lab.depth_intrinsics != lab.true_depth_intrinsics
    # the depth scale bias: valid pixels read the true depth times the scale
    valid = frame.depth_m > 0
    ratio = frame.depth_m[valid] / frame.depth_clean_m[valid]
    assert np.median(ratio) == pytest.approx(lab.lab.depth_scale, rel=1e-6)
    assert abs(lab.lab.depth_scale - 1.0) > 1e-4


def test_a_view_deprojected_with_the_true_intrinsics_is_the_true_cloud():
    """Given the TRUE intrinsics (as a calibration that solved them gives), the cloud lands
    where the object is; with the nominal ones it is off by the focal error."""
    from yoeo_robot.sim.world import place_object, render_object_view
    from yoeo_robot.synth.noise import DepthNoise

    spec = LabErrorSpec.zero().model_copy(update={"focal_percent": 5.0})  # fx +5.5 %, fy -3.4 %
    lab = default_world(1, lab=spec)
    assert lab.true_depth_intrinsics != lab.depth_intrinsics
    placed = place_object(default_world(1), "cabinet", np.random.default_rng(2))
    exact, _ = render_object_view(
        default_world(1), placed, np.random.default_rng(3), n_points=4096, noise=DepthNoise.none()
    )
    views = {}
    for name, K in (("nominal", None), ("true", lab.true_depth_intrinsics)):
        scene, frame = render_object_view(
            lab,
            placed,
            np.random.default_rng(3),
            n_points=4096,
            noise=DepthNoise.none(),
            depth_intrinsics=K,
        )
        assert frame.intrinsics == (lab.depth_intrinsics if K is None else K)
        views[name] = scene

    def spread(scene):  # the object's lateral extent in the camera frame [m]
        obj = scene.points[scene.object_mask] if scene.object_mask is not None else None
        assert obj is not None and len(obj) > 100
        return np.quantile(obj[:, :2], 0.98, axis=0) - np.quantile(obj[:, :2], 0.02, axis=0)

    truth = spread(exact)
    off_true = np.max(np.abs(spread(views["true"]) / truth - 1.0))
    off_nominal = np.max(np.abs(spread(views["nominal"]) / truth - 1.0))
    # (4096 random pixels: the 2-98 % span itself scatters by about half a percent)
    assert off_true < 0.01 and off_nominal > 0.025
    assert off_true < off_nominal / 2


def test_a_run_deprojects_with_the_calibrations_solved_intrinsics():
    from types import SimpleNamespace

    from yoeo_robot.calibration.result import UsedIntrinsics
    from yoeo_robot.camera import aligned_depth_intrinsics
    from yoeo_robot.run.stages import solved_depth_intrinsics

    world = default_world(3, lab=LabErrorSpec())
    solved = world.true_intrinsics
    res = SimpleNamespace(calibration=SimpleNamespace(intrinsics=UsedIntrinsics(solved, "solved")))
    depth = solved_depth_intrinsics(res, world)
    assert depth == aligned_depth_intrinsics(
        solved, world.intrinsics.width // world.depth_intrinsics.width
    )
    assert (depth.width, depth.height) == (
        world.depth_intrinsics.width,
        world.depth_intrinsics.height,
    )
    nominal = SimpleNamespace(
        calibration=SimpleNamespace(intrinsics=UsedIntrinsics(solved, "nominal"))
    )
    assert solved_depth_intrinsics(nominal, world) is None
    older = SimpleNamespace(calibration=SimpleNamespace(intrinsics=None))  # a file without it
    assert solved_depth_intrinsics(older, world) is None
