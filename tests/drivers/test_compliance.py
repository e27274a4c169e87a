"""Admittance on a constrained motion (yoeo_robot.drivers.compliance) and the offset fade."""

from __future__ import annotations

import numpy as np
import pytest
from driver_helpers import make_arm, move

from yoeo_robot.drivers.compliance import Admittance, numeric_tool_jacobian, wrench_from_torque
from yoeo_robot.drivers.config import ComplianceConfig
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.trajectory import JointTrajectory, fade_offset


@pytest.fixture(scope="module")
def robot():
    return load_robot("j2n6s300")


def _line_trajectory(robot, q0, direction, distance=0.1, duration=2.0):
    """A joint trajectory whose tool moves ``distance`` along ``direction`` (small, so the
    joint-space line is near straight in Cartesian space)."""
    J = robot.tool_jacobian(q0, local=False)
    dq = np.linalg.lstsq(J, np.concatenate([direction * distance, np.zeros(3)]), rcond=None)[0]
    t = np.arange(0.0, duration + 1e-9, 0.01)
    s = t / duration
    q = q0 + np.outer(s, dq)
    qd = np.tile(dq / duration, (len(t), 1))
    return JointTrajectory(t=t, q=q, qd=qd, qdd=np.zeros_like(q))


def test_numeric_jacobian_matches_pinocchio(robot):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.home_q + rng.normal(0.0, 0.3, 6)
        np.testing.assert_allclose(
            numeric_tool_jacobian(robot.fk, q), robot.tool_jacobian(q, local=False), atol=1e-6
        )


def test_wrench_from_torque_inverts_the_static_balance(robot):
    J = robot.tool_jacobian(robot.home_q, local=False)
    wrench = np.array([3.0, -7.0, 12.0, 0.4, -0.2, 0.1])
    tau = -J.T @ wrench  # what the actuators hold against that wrench at rest
    np.testing.assert_allclose(wrench_from_torque(J, tau), wrench, atol=2e-3)  # damped


def _torque_for(robot, q, force):
    J = robot.tool_jacobian(q, local=False)
    return -J.T @ np.concatenate([force, np.zeros(3)])


def test_yields_across_the_path_not_along_it(robot):
    x = np.array([1.0, 0.0, 0.0])
    traj = _line_trajectory(robot, robot.home_q, x)
    config = ComplianceConfig(gain_mm_s_per_n=2.0, deadband_n=3.0)
    adm = Admittance(config, robot.fk, traj, 0.01)
    q, qd = traj.q[10], traj.qd[10]
    along = robot.tool_jacobian(q, local=False)[:3] @ qd
    along /= np.linalg.norm(along)  # the planned tool direction there (about x)
    assert along @ x > 0.99
    y = np.array([0.0, 1.0, 0.0])
    across = y - (y @ along) * along
    across /= np.linalg.norm(across)
    # 20 N along the path (a drawer that resists): no yield
    rate = adm.update(q, qd, _torque_for(robot, q, 20.0 * along))
    assert np.allclose(rate, 0.0) and np.allclose(adm.offset, 0.0)
    # 2 N across (inside the dead band): no yield
    assert np.allclose(adm.update(q, qd, _torque_for(robot, q, 2.0 * across)), 0.0)
    # 13 N across plus 20 N along: 2 mm/s per newton over the dead band, across only
    for _ in range(100):
        adm.update(q, qd, _torque_for(robot, q, 13.0 * across + 20.0 * along))
    np.testing.assert_allclose(adm.offset, 0.02 * across, atol=2e-4)
    # the joint offset moves the tool by that offset (orientation kept)
    moved = robot.fk(q + adm.dq)
    np.testing.assert_allclose(moved[:3, 3] - robot.fk(q)[:3, 3], adm.offset, atol=1.5e-3)
    np.testing.assert_allclose(moved[:3, :3], robot.fk(q)[:3, :3], atol=2e-3)
    assert adm.summary()["peak_across_n"] == pytest.approx(13.0, abs=0.05)


def test_a_twist_yields_in_every_direction(robot):
    # the last joint turns the hand about its own axis: the tool point stays put (a knob)
    q0 = robot.home_q
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    q = q0 + np.outer(t / 2.0, np.deg2rad([0, 0, 0, 0, 0, 90.0]))
    qd = np.tile(np.deg2rad([0, 0, 0, 0, 0, 45.0]), (len(t), 1))
    twist = JointTrajectory(t=t, q=q, qd=qd, qdd=np.zeros_like(q))
    adm = Admittance(ComplianceConfig(), robot.fk, twist, 0.01)
    assert adm.twist and adm.direction is None
    k = 50
    for direction in np.eye(3):
        before = adm.offset.copy()
        adm.update(q[k], qd[k], _torque_for(robot, q[k], 13.0 * direction))
        step = adm.offset - before
        assert step @ direction == pytest.approx(0.002 * 10.0 * 0.01, rel=0.02)
    # a line is not a twist: the force along it is not yielded to
    line = _line_trajectory(robot, q0, np.array([1.0, 0.0, 0.0]))
    assert not Admittance(ComplianceConfig(), robot.fk, line, 0.01).twist


def test_offset_and_its_speed_are_bounded(robot):
    x = np.array([1.0, 0.0, 0.0])
    traj = _line_trajectory(robot, robot.home_q, x)
    config = ComplianceConfig(gain_mm_s_per_n=20.0, max_offset_mm=10.0, max_speed_mm_s=5.0)
    adm = Admittance(config, robot.fk, traj, 0.01)
    q, qd = traj.q[10], traj.qd[10]
    tau = _torque_for(robot, q, np.array([0.0, 0.0, 100.0]))
    adm.update(q, qd, tau)
    assert np.linalg.norm(adm.offset) == pytest.approx(5e-5, rel=1e-6)  # 5 mm/s for 10 ms
    for _ in range(1000):
        adm.update(q, qd, tau)
    assert np.linalg.norm(adm.offset) <= 0.010 + 1e-9
    assert adm.summary()["at_offset_bound"]


def test_a_backend_without_torque_runs_the_motion_stiff():
    arm = make_arm()
    try:
        log = arm.execute(move(arm, [5, 0, 0, 0, 0, 0]), compliance=ComplianceConfig())
        assert log.status == "completed"
        assert log.compliance == {"active": False, "why": "the backend reports no torque"}
        assert log.summary()["compliance"]["active"] is False
    finally:
        arm.close()


def test_compliance_is_on_by_default_and_validated():
    from pydantic import ValidationError

    from yoeo_robot.drivers.config import ControlConfig

    assert ControlConfig().compliance.enabled
    with pytest.raises(ValidationError):
        ComplianceConfig(max_offset_mm=-1.0)
    with pytest.raises(ValidationError):
        ComplianceConfig(stiffness=3.0)


def test_fade_offset_starts_off_the_plan_and_ends_on_it(robot):
    traj = _line_trajectory(robot, robot.home_q, np.array([0.0, 0.0, 1.0]))
    offset = np.deg2rad([1.0, -2.0, 0.5, 0.0, 3.0, -1.0])
    faded = fade_offset(traj, offset)
    np.testing.assert_allclose(faded.q[0], traj.q[0] + offset, atol=1e-12)
    np.testing.assert_allclose(faded.q[-1], traj.q[-1], atol=1e-12)
    np.testing.assert_allclose(faded.qd[[0, -1]], traj.qd[[0, -1]], atol=1e-12)
    # its velocity is the derivative of its positions
    np.testing.assert_allclose(
        np.gradient(faded.q, traj.dt, axis=0)[5:-5], faded.qd[5:-5], atol=1e-4
    )


def test_contact_guard_triggers_on_the_force_grown_since_the_start(robot):
    from yoeo_robot.drivers.compliance import ContactGuard
    from yoeo_robot.drivers.config import ContactGuardConfig

    x = np.array([1.0, 0.0, 0.0])
    traj = _line_trajectory(robot, robot.home_q, x, distance=0.1)
    guard = ContactGuard(ContactGuardConfig(force_n=8.0, max_short_mm=30.0), robot.fk, traj)
    q = traj.q[100]  # halfway
    short_mm = 1000.0 * np.linalg.norm(robot.fk(traj.q[-1])[:3, 3] - robot.fk(q)[:3, 3])
    assert 40.0 < short_mm < 60.0
    # a steady 20 N at the start (a preload, a gravity model's error) is the baseline
    preload = _torque_for(robot, q, np.array([0.0, 0.0, 20.0]))
    for _ in range(5):
        assert not guard.update(q, preload)
    assert not guard.update(q, _torque_for(robot, q, np.array([-6.0, 0.0, 20.0])))
    assert guard.update(q, _torque_for(robot, q, np.array([-9.0, 0.0, 20.0])))
    assert guard.hit["force_n"] == pytest.approx(9.0, abs=0.05)
    assert guard.hit["short_mm"] == pytest.approx(short_mm, abs=0.1)
    assert not guard.hit["at_grasp"]
    near = ContactGuard(ContactGuardConfig(max_short_mm=60.0), robot.fk, traj)
    for _ in range(5):
        near.update(q, preload)
    assert near.update(q, _torque_for(robot, q, np.array([-9.0, 0.0, 20.0])))
    assert near.hit["at_grasp"] and near.summary()["triggered"]


def _reach_into_the_front(max_short_mm: float | None):
    """The open hand driven straight at the cabinet's drawer front, planned to end 5 cm
    inside it, with the contact guard on (``max_short_mm``)."""
    from yoeo_robot.drivers.config import ContactGuardConfig
    from yoeo_robot.drivers.physics import open_physics_driver
    from yoeo_robot.geometry import make_T, rotation_about
    from yoeo_robot.planning.ik import solve_ik
    from yoeo_robot.planning.paths import follow_path, line_path
    from yoeo_robot.planning.timing import parametrize
    from yoeo_robot.sim.physics import PhysicsWorld
    from yoeo_robot.sim.physics.examples import cabinet_with_drawer
    from yoeo_robot.sim.world import PlacedObject, TableSpec

    robot = load_robot("j2n6s300")
    R = rotation_about(np.array([0.0, 0.0, 1.0]), -np.pi / 2)
    placed = PlacedObject(
        cabinet_with_drawer(), make_T(R, np.array([0.8, -0.25, 0.0])), -R[:, 1], 0
    )
    approach = -placed.facing_base
    z = np.array([0.0, 0.0, 1.0])
    knob = placed.base_T_part(1)
    cap = knob[:3, 3] + knob[:3, :3] @ [0.0, 0.0, placed.obj.parts[1].extents[2] / 2 - 0.005]
    # 12 cm beside the knob, 5 cm behind the front (the cap's centre stands 2.7 cm proud)
    end = cap + 0.12 * np.cross(approach, z) + (0.027 + 0.05) * approach
    R_tool = np.column_stack([z, np.cross(approach, z), approach])
    start = make_T(R_tool, end - 0.25 * approach)
    world = PhysicsWorld.build(
        placed=placed, table=TableSpec(), arm_q=solve_ik(robot, start, robot.home_q).q
    )
    arm = open_physics_driver(world)
    arm.connect()
    waypoints = follow_path(
        robot, line_path(world.tool_pose(), approach, 0.25), arm.joint_positions()
    )
    reach = parametrize(robot, waypoints, phase="contact", tool_speed_cap_mps=0.05).trajectory
    guard = None if max_short_mm is None else ContactGuardConfig(max_short_mm=max_short_mm)
    try:
        return world, arm, arm.execute(reach, guard=guard), None
    except Exception as exc:  # what the test looks at
        return world, arm, getattr(exc, "log", None), exc


def test_a_reach_into_a_surface_stops_at_contact():
    """Unguarded, the hand drives into the drawer front until a joint's torque limit stops
    it; guarded, the reach ends at 8 N more than at its start: a strike (exit 5, reason
    contact) 5 cm short of the plan's end, the grasp when that is within max_short_mm."""
    from yoeo_robot.drivers.errors import MotionFault

    world, arm, log, raised = _reach_into_the_front(None)
    try:
        assert isinstance(raised, MotionFault) and raised.reason == "torque"
        strained = arm.peak_torque_nm / world.torque_limit
    finally:
        arm.close()
    world, arm, log, raised = _reach_into_the_front(30.0)
    try:
        assert isinstance(raised, MotionFault) and raised.reason == "contact"
        assert raised.exit_code == 5 and "before the end of the reach" in str(raised)
        assert log.guard["triggered"] and not log.guard["at_grasp"]
        assert 30.0 < log.guard["short_mm"] < 70.0
        assert np.max(arm.peak_torque_nm / world.torque_limit) < 0.5 * np.max(strained)
    finally:
        arm.close()
    world, arm, log, raised = _reach_into_the_front(120.0)
    try:
        assert raised is None and log.status == "completed"
        assert log.message.startswith("completed at contact")
        assert log.guard["at_grasp"]
        arm.clock.sleep(0.5)  # stopped: it comes to rest, not pressing on
        assert np.abs(arm.joint_velocities()).max() < arm.limits.rest_speed_rad_s
        assert np.all(np.abs(arm.joint_torques()) < 0.5 * world.torque_limit)
    finally:
        arm.close()
