"""The physics backend: the safety layer's 100 Hz stream on the MuJoCo arm, fingers included."""

from __future__ import annotations

import numpy as np
import pytest
from driver_helpers import make_arm, move

from yoeo_robot.drivers.physics import PhysicsArm, open_physics_driver
from yoeo_robot.sim.physics import PhysicsWorld

DELTA_DEG = [20, -15, 15, 30, -25, 35]


@pytest.fixture
def physics_arm():
    arm = open_physics_driver(PhysicsWorld.build())
    arm.connect()
    yield arm
    arm.close()


def test_planned_move_tracks_the_plan_and_ends_at_rest(physics_arm):
    arm: PhysicsArm = physics_arm
    world = arm.world
    q_start = world.arm_q
    traj = move(arm, DELTA_DEG)
    log = arm.execute(traj)
    assert log.status == "completed"
    tracking_deg = np.rad2deg(np.abs(log.tracking_error_rad)).max()
    assert tracking_deg < 0.1 * np.rad2deg(arm.limits.max_tracking_error_rad)
    assert np.rad2deg(log.final_error_rad()).max() <= 0.05 + 1e-9
    # the world's arm itself went there and stands still
    np.testing.assert_allclose(world.arm_q, traj.q[-1], atol=np.deg2rad(0.1))
    assert not np.allclose(world.arm_q, q_start, atol=np.deg2rad(5))
    assert np.abs(world.arm_qdot).max() < arm.limits.rest_speed_rad_s
    # one world tick per 10 ms of the driver's clock, and torques are reported
    assert world.time_s == pytest.approx(arm.clock.now(), abs=0.011)
    torque = arm.joint_torques()
    assert torque.shape == (6,) and np.all(np.abs(torque) <= world.torque_limit + 1e-9)
    assert np.abs(torque[1:3]).max() > 0.5  # gravity on the shoulder and elbow


def test_mock_gives_the_same_kind_of_log(physics_arm):
    mock = make_arm()
    try:
        log_mock = mock.execute(move(mock, DELTA_DEG))
    finally:
        mock.close()
    log_phys = physics_arm.execute(move(physics_arm, DELTA_DEG))
    assert log_phys.status == log_mock.status == "completed"
    assert log_phys.backend == "physics" and log_mock.backend == "mock"
    summary_phys, summary_mock = log_phys.summary(), log_mock.summary()
    assert summary_phys.keys() == summary_mock.keys()
    assert abs(len(log_phys) - len(log_mock)) <= 30  # same plan, settles about as fast
    for name in ("q_planned", "q_measured", "qd_commanded", "phase"):
        assert getattr(log_phys, name).shape[1:] == getattr(log_mock, name).shape[1:]
    np.testing.assert_array_equal(log_phys.phase[:100], log_mock.phase[:100])


def test_stream_end_stops_the_arm(physics_arm):
    arm = physics_arm
    # jogging: the watchdog stops the arm when the next command does not follow
    arm.send_velocity(np.deg2rad([10, 0, 0, 0, 0, 0]))
    arm.clock.sleep(0.3)
    assert arm.fault is not None and "watchdog" in arm.fault
    assert abs(arm.world.arm_qdot[0]) < np.deg2rad(0.5)


def test_gripper_commands_move_the_fingers(physics_arm):
    arm = physics_arm
    closed = arm.close_gripper(mode="force")
    assert closed.closure.min() > 0.95 and not closed.contact  # nothing between them
    assert np.all(arm.world.finger_q > 0.9 * arm.world.config.hand.travel_rad)
    half = arm.close_gripper(closure=0.5)
    np.testing.assert_allclose(half.closure, 0.5, atol=0.02)
    opened = arm.open_gripper()
    assert opened.closure.max() < 0.02
    assert arm.status().to_dict()["extra"]["torque_limit_nm"][0] == pytest.approx(30.5)


def test_needs_a_simulated_clock():
    from yoeo_robot.drivers.clock import RealClock

    with pytest.raises(ValueError, match="simulated time"):
        open_physics_driver(PhysicsWorld.build(), clock=RealClock())


# ---------------------------------------------------------------------------- torque limit


def _pull_drawer(*, locked: bool, off_axis_deg: float = 0.0, compliance=None):
    """Grasp the knob (scripted, on the world), close the hand and pull 0.15 m straight out
    along a planned Cartesian line (turned ``off_axis_deg`` about the vertical from the
    drawer's axis: an axis estimated wrong), both through the physics driver, with
    ``compliance`` (a ComplianceConfig, or None: stiff); returns the world, the driver and
    what the pull raised (None when it completed) and the execution log."""
    from yoeo_robot.geometry import make_T, rotation_about
    from yoeo_robot.planning.ik import solve_ik
    from yoeo_robot.planning.paths import follow_path, line_path
    from yoeo_robot.planning.robot import load_robot
    from yoeo_robot.planning.timing import parametrize
    from yoeo_robot.sim.physics import scripted
    from yoeo_robot.sim.physics.examples import cabinet_with_drawer
    from yoeo_robot.sim.world import PlacedObject, TableSpec

    robot = load_robot("j2n6s300")
    R = rotation_about(np.array([0.0, 0.0, 1.0]), -np.pi / 2)
    placed = PlacedObject(
        cabinet_with_drawer(), make_T(R, np.array([0.8, -0.25, 0.0])), -R[:, 1], 0
    )
    knob = placed.base_T_part(1)
    cap_centre = knob[:3, 3] + knob[:3, :3] @ [0.0, 0.0, placed.obj.parts[1].extents[2] / 2 - 0.005]
    approach = -placed.facing_base
    z = np.array([0.0, 0.0, 1.0])
    grasp = make_T(np.column_stack([z, np.cross(approach, z), approach]), cap_centre)
    pregrasp = grasp.copy()
    pregrasp[:3, 3] -= 0.10 * approach
    world = PhysicsWorld.build(
        placed=placed,
        table=TableSpec(),
        arm_q=solve_ik(robot, pregrasp, robot.home_q).q,
        locked_parts=[0] if locked else [],
    )
    scripted.move_tool(world, grasp, speed_mps=0.08)
    arm = open_physics_driver(world)
    arm.connect()
    grip = arm.close_gripper(mode="force")
    assert grip.contact  # the fingers stopped on the knob
    direction = rotation_about(z, np.deg2rad(off_axis_deg)) @ placed.facing_base
    waypoints = follow_path(
        robot, line_path(world.tool_pose(), direction, 0.15), arm.joint_positions()
    )
    pull = parametrize(robot, waypoints, phase="contact", tool_speed_cap_mps=0.05).trajectory
    try:
        log = arm.execute(pull, compliance=compliance)
    except Exception as exc:  # what the test looks at
        return world, arm, exc, getattr(exc, "log", None)
    return world, arm, None, log


def test_pulling_a_locked_drawer_trips_the_torque_limit():
    from yoeo_robot.drivers.errors import MotionFault

    world, arm, raised, _ = _pull_drawer(locked=True)
    try:
        assert isinstance(raised, MotionFault)
        assert raised.reason == "torque" and raised.exit_code == 5
        assert "torque" in str(raised) and "arm stopped: at rest" in str(raised)
        assert raised.log is not None and raised.log.status == "fault"
        # the limit is 90 % of the actuators' own, and the arm got there, not past the actuators'
        np.testing.assert_allclose(arm.limits.max_torque_nm, 0.9 * world.torque_limit)
        assert np.any(arm.peak_torque_nm > arm.limits.max_torque_nm)
        assert np.all(arm.peak_torque_nm <= world.torque_limit + 1e-9)
        assert abs(world.object_joint(0)) < 1e-3
        assert np.abs(world.arm_qdot).max() < arm.limits.rest_speed_rad_s
        assert arm.fault is not None
        # stopped, the arm holds where it is instead of leaning on the drawer
        arm.clock.sleep(1.0)
        assert np.all(np.abs(arm.joint_torques()) < 0.5 * world.torque_limit)
    finally:
        arm.close()


def test_the_same_pull_opens_a_free_drawer_within_the_limit():
    world, arm, raised, _ = _pull_drawer(locked=False)
    try:
        assert raised is None
        assert world.object_joint(0) > 0.1
        assert np.all(arm.peak_torque_nm < 0.75 * world.torque_limit)
    finally:
        arm.close()


def test_torque_limit_needs_a_backend_that_reports_torque():
    from yoeo_robot.errors import ConfigError

    with pytest.raises(ConfigError, match="reports no joint torques"):
        make_arm(safety=dict(max_torque_nm=[30.0, 30.0, 30.0, 6.0, 6.0, 6.0]))


def test_torque_limit_config_is_off_by_default_and_validated():
    from pydantic import ValidationError

    from yoeo_robot.drivers.config import SafetyConfig

    assert SafetyConfig().max_torque_nm is None
    with pytest.raises(ValidationError, match="max_torque_nm has 2 entries"):
        SafetyConfig(max_torque_nm=[1.0, 2.0])
    with pytest.raises(ValidationError, match=r"max_torque_nm\[3\] must be > 0"):
        SafetyConfig(max_torque_nm=[30.0, 30.0, 30.0, 0.0, 6.0, 6.0])
    # an explicit limit wins over the world's fraction; the fraction None is no limit
    from yoeo_robot.drivers.physics import PhysicsDriverConfig

    world = PhysicsWorld.build()
    explicit = PhysicsDriverConfig(safety=SafetyConfig(max_torque_nm=[20.0] * 3 + [5.0] * 3))
    np.testing.assert_allclose(
        open_physics_driver(world, explicit).limits.max_torque_nm, [20.0] * 3 + [5.0] * 3
    )
    off = PhysicsDriverConfig(torque_limit_fraction=None)
    assert open_physics_driver(world, off).limits.max_torque_nm is None


# ---------------------------------------------------------------------------- compliance


def test_a_pull_off_the_drawer_axis_strains_stiff_and_completes_compliant():
    """A pull 10 deg off the drawer's axis: the stiff arm pushes the drawer against its rail
    until the torque limit stops it; with compliance the tool yields across its path and
    the drawer comes out as far as on the axis, at the on-axis pull's torques."""
    from yoeo_robot.drivers.config import ComplianceConfig
    from yoeo_robot.drivers.errors import MotionFault

    world, arm, raised, _ = _pull_drawer(locked=False, off_axis_deg=10.0)
    try:
        assert isinstance(raised, MotionFault) and raised.reason == "torque"
        assert world.object_joint(0) < 0.08
    finally:
        arm.close()
    world, arm, raised, log = _pull_drawer(
        locked=False, off_axis_deg=10.0, compliance=ComplianceConfig()
    )
    try:
        assert raised is None
        assert world.object_joint(0) > 0.12
        assert np.all(arm.peak_torque_nm < 0.75 * world.torque_limit)
        info = log.compliance
        assert info["active"] and not info["at_offset_bound"]
        # sin(10 deg) * 0.15 m = 26 mm across the path, less what the fingers gave
        assert 10.0 < info["offset_norm_mm"] < 40.0
    finally:
        arm.close()


def test_compliance_does_not_give_way_to_a_locked_drawer():
    """The force along the path is not yielded to: a locked drawer still trips the limit."""
    from yoeo_robot.drivers.config import ComplianceConfig
    from yoeo_robot.drivers.errors import MotionFault

    world, arm, raised, _ = _pull_drawer(locked=True, compliance=ComplianceConfig())
    try:
        assert isinstance(raised, MotionFault) and raised.reason == "torque"
        assert abs(world.object_joint(0)) < 1e-3
        assert raised.log.compliance["active"]
        assert raised.log.compliance["peak_force_n"] > 50.0
        assert raised.log.compliance["offset_norm_mm"] < 5.0
    finally:
        arm.close()
