"""Each safety rule: refused before anything is sent, and enforced (clip or stop) in motion."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from driver_helpers import make_arm, mock_config, move

from yoeo_robot.drivers.errors import (
    AccelerationLimitRefusal,
    DriverFault,
    JointLimitRefusal,
    MotionFault,
    StartStateRefusal,
    StepLimitRefusal,
    TrajectoryMismatchRefusal,
    VelocityLimitRefusal,
    WorkspaceRefusal,
)
from yoeo_robot.drivers.safety import SafetyLimits, check_trajectory, clip_velocity
from yoeo_robot.errors import SafetyRefusal
from yoeo_robot.trajectory import JointTrajectory


def _replace(traj: JointTrajectory, **arrays) -> JointTrajectory:
    return dataclasses.replace(traj, **arrays)


def _refused(arm, traj, error_type, *words):
    before = arm.commands_received
    with pytest.raises(error_type) as info:
        arm.execute(traj)
    assert isinstance(info.value, SafetyRefusal)
    assert info.value.exit_code == 4
    assert arm.commands_received == before, "a refused trajectory must send nothing"
    for word in words:
        assert word in str(info.value)
    return info.value


def test_joint_limit_refused_naming_joint_and_limit(arm):
    # joint 2 home 167.5 deg; its upper limit is 313 deg, less the 2 deg margin
    traj = move(arm, [0, 10, 0, 0, 0, 0])
    q = traj.q.copy()
    q[-20:, 1] = np.deg2rad(312.0)
    err = _refused(arm, _replace(traj, q=q), JointLimitRefusal, "joint 2", "313.00 deg", "margin")
    assert err.joint == 1
    assert err.sample == len(q) - 20


def test_speed_refused(arm):
    traj = move(arm, [30, 0, 0, 0, 0, 0])
    qd = traj.qd.copy()
    qd[50, 0] = np.deg2rad(40.0)  # cap 36 deg/s
    err = _refused(arm, _replace(traj, qd=qd), VelocityLimitRefusal, "joint 1", "36.00 deg/s")
    assert err.sample == 50


def test_acceleration_refused(arm):
    traj = move(arm, [0, 0, 0, 30, 0, 0])
    qdd = traj.qdd.copy()
    qdd[10, 3] = np.deg2rad(-200.0)  # cap 160 deg/s^2 for joint 4
    _refused(arm, _replace(traj, qdd=qdd), AccelerationLimitRefusal, "joint 4", "160.00")


def test_velocity_jump_at_start_and_nonzero_end_refused(arm):
    traj = move(arm, [20, 0, 0, 0, 0, 0])
    qd = traj.qd.copy()
    qd[0, 0] = np.deg2rad(10.0)
    _refused(arm, _replace(traj, qd=qd), AccelerationLimitRefusal, "starts")
    qd = traj.qd.copy()
    qd[-1, 0] = np.deg2rad(10.0)
    _refused(arm, _replace(traj, qd=qd), AccelerationLimitRefusal, "ends")


def test_step_refused(arm):
    traj = move(arm, [0, 0, 10, 0, 0, 0])
    q = traj.q.copy()
    q[40:, 2] += np.deg2rad(1.0)  # a 1 deg jump in one 10 ms cycle (cap 0.6)
    _refused(arm, _replace(traj, q=q), StepLimitRefusal, "joint 3", "samples 39 and 40")


def _twice_as_fast(traj: JointTrajectory) -> JointTrajectory:
    """The same plan with every position moved twice as far from the start, ``qd`` as it was
    (an edited or corrupt plan: its velocities no longer describe its positions)."""
    return _replace(traj, q=traj.q[0] + 2.0 * (traj.q - traj.q[0]))


def test_positions_twice_as_fast_as_allowed_are_refused_whatever_qd_says(arm):
    # at 0.8 of the 36 deg/s cap, doubled: 57.6 deg/s, under the old 0.6 deg (60 deg/s)
    # per-cycle step cap, and qd unchanged within every cap
    traj = move(arm, [30, 0, 0, 0, 0, 0], scale=0.8)
    assert np.rad2deg(np.abs(np.diff(_twice_as_fast(traj).q, axis=0))).max() < 0.6
    err = _refused(arm, _twice_as_fast(traj), StepLimitRefusal, "joint 1", "36.00 deg/s")
    assert err.limit == pytest.approx(np.deg2rad(0.36))  # the cap follows the speed cap


def test_positions_that_disagree_with_qd_are_refused(arm):
    # at 0.3 of the cap, doubled (21.6 deg/s) stays under every cap: only q against qd shows it
    traj = move(arm, [0, 0, 0, 0, 20, 0], scale=0.3)
    err = _refused(
        arm, _twice_as_fast(traj), TrajectoryMismatchRefusal, "joint 5", "the velocities say"
    )
    assert err.joint == 4


def test_velocities_faster_than_the_acceleration_cap_are_refused_whatever_qdd_says(arm):
    # a short move at the acceleration cap re-timed to half its duration: q and qd agree,
    # speeds stay under their cap, qdd as it was; the velocities change 4x too fast
    traj = move(arm, [0, 1, 0, 0, 0, 0], scale=1.0)
    assert len(traj) % 2 == 1  # every other sample keeps the last one
    n = len(traj) // 2 + 1
    fast = JointTrajectory(t=traj.t[:n], q=traj.q[::2], qd=2.0 * traj.qd[::2], qdd=traj.qdd[::2])
    _refused(arm, fast, TrajectoryMismatchRefusal, "joint 2", "acceleration cap allows")


def test_the_plans_of_the_planner_and_the_driver_pass_the_consistency_checks(arm):
    for scale in (0.2, 0.5, 0.8, 1.0):
        for delta in ([40, -30, 35, 60, -50, 70], [1, 0, 0, 0, 0, 0], [0, 0, 0.01, 0, 0, 0]):
            traj = move(arm, delta, scale=scale)
            check_trajectory(traj, arm.limits, q_start=arm.joint_positions())


def test_check_plan_safety_refuses_an_edited_plan_before_anything_moves(arm):
    from types import SimpleNamespace

    from yoeo_robot.planning.planner import Segment
    from yoeo_robot.run.execute import check_plan_safety

    traj = move(arm, [30, 0, 0, 0, 0, 0], scale=0.8)
    plan = SimpleNamespace(
        segments=(Segment(kind="move", name="approach", description="", trajectory=traj),)
    )
    assert check_plan_safety(plan, arm.limits, arm.joint_positions())["moves_checked"] == 1
    edited = SimpleNamespace(
        segments=(
            Segment(kind="move", name="approach", description="", trajectory=_twice_as_fast(traj)),
        )
    )
    with pytest.raises(SafetyRefusal) as info:
        check_plan_safety(edited, arm.limits, arm.joint_positions())
    assert info.value.exit_code == 4 and arm.commands_received == 0


def test_workspace_refused():
    # a box whose floor is just under the home pose's tool height
    arm = make_arm()
    z = arm.tool_pose()[2, 3]
    arm.close()
    ws = dict(min_m=(-0.85, -0.85, z - 0.02), max_m=(0.85, 0.85, 1.15))
    arm = make_arm(mock_config(safety=dict(workspace=ws)))
    traj = move(arm, [0, 20, 0, 0, 0, 0])
    _refused(arm, traj, WorkspaceRefusal, "workspace box", "z = ")
    arm.close()


def test_start_mismatch_and_malformed_refused(arm):
    traj = move(arm, [10, 0, 0, 0, 0, 0])
    _refused(arm, _replace(traj, q=traj.q + np.deg2rad(3.0)), StartStateRefusal, "starts at")
    q = traj.q.copy()
    q[5, 4] = np.nan
    _refused(arm, _replace(traj, q=q), StartStateRefusal, "not finite", "joint 5")
    _refused(arm, _replace(traj, dt=0.02), StartStateRefusal, "dt")
    five = JointTrajectory(t=traj.t, q=traj.q[:, :5], qd=traj.qd[:, :5], qdd=traj.qdd[:, :5])
    _refused(arm, five, StartStateRefusal, "5 joints")


# ---------------------------------------------------------------------- during motion


def _limits(**overrides) -> SafetyLimits:
    base = dict(
        lower=np.array([-np.inf, 1.0]),
        upper=np.array([np.inf, 2.0]),
        margin_rad=0.05,
        max_speed=np.array([0.6, 0.6]),
        max_accel=np.array([2.0, 2.0]),
        max_step_rad=np.deg2rad(0.6),
    )
    base.update(overrides)
    return SafetyLimits(**base)


def test_clip_speed_accel_step_and_limit_envelope():
    lim = _limits()
    # speed then acceleration against the previous command
    r = clip_velocity(np.array([5.0, 0.0]), np.array([0.0, 1.5]), np.array([0.55, 0.0]), 0.01, lim)
    assert r.qd[0] == pytest.approx(0.57)  # 0.55 + 2.0 * 0.01, below the 0.6 cap
    assert "accel" in r.rules and r.clipped[0] and not r.clipped[1]
    # step cap stricter than the speed cap
    lim2 = _limits(max_step_rad=0.003)
    r = clip_velocity(np.array([0.5, 0.0]), np.array([0.0, 1.5]), np.array([0.5, 0.0]), 0.01, lim2)
    assert r.qd[0] == pytest.approx(0.3) and "step" in r.rules
    # braking envelope: 1 mrad before the upper margin, moving up at the previous speed
    q = np.array([0.0, 2.0 - 0.05 - 0.001])
    r = clip_velocity(np.array([0.0, 0.5]), q, np.array([0.0, 0.5]), 0.01, lim)
    assert r.qd[1] <= 0.001 / 0.01 + 1e-12 and "limit" in r.rules
    # beyond the margin: only motion away from the limit
    q = np.array([0.0, 1.99])
    r = clip_velocity(np.array([0.0, 0.3]), q, np.array([0.0, 0.0]), 0.01, lim)
    assert r.qd[1] == 0.0
    r = clip_velocity(np.array([0.0, -0.01]), q, np.array([0.0, 0.0]), 0.01, lim)
    assert r.qd[1] == pytest.approx(-0.01)
    # NaN requests become zero
    r = clip_velocity(np.array([np.nan, 0.0]), q, np.zeros(2), 0.01, lim)
    assert r.qd[0] == 0.0 and "nan" in r.rules


def test_speed_and_accel_caps_clip_a_large_correction_in_motion():
    # a start offset within the tolerance and a very high gain ask for more than the caps
    arm = make_arm(mock_config(control=dict(kp_per_s=30.0)))
    traj = move(arm, [20, 0, 0, 0, 0, 0])
    traj = _replace(traj, q=traj.q + np.deg2rad([1.5, 0, 0, 0, 0, 0]))
    log = arm.execute(traj)
    assert log.status == "completed"
    assert log.clipped[:, 0].any()
    cmd = log.qd_commanded
    assert np.all(np.abs(cmd) <= arm.limits.max_speed + 1e-12)
    assert np.all(np.abs(np.diff(cmd, axis=0)) <= arm.limits.max_accel * 0.01 + 1e-9)
    arm.close()


def test_jogging_toward_a_limit_stops_at_the_margin():
    # joint 3 (19..341 deg, 2 deg margin): start at 24 deg and keep pushing down
    arm = make_arm(mock=dict(initial_deg=[275, 167.5, 24, 241, 82.7, 75.5]))
    lower_safe = arm.limits.safe_lower[2]
    for _ in range(400):
        arm.send_velocity(np.deg2rad([0, 0, -30, 0, 0, 0]))
        arm.clock.sleep(0.01)
    q, qd = arm.true_state()
    assert q[2] >= lower_safe - np.deg2rad(0.02)
    assert abs(qd[2]) < np.deg2rad(0.5)
    arm.close()


def test_workspace_exit_during_jog_stops_the_arm():
    arm = make_arm()
    z = arm.tool_pose()[2, 3]
    arm.close()
    ws = dict(min_m=(-0.85, -0.85, z - 0.01), max_m=(0.85, 0.85, 1.15))
    arm = make_arm(mock_config(safety=dict(workspace=ws)))
    with pytest.raises(MotionFault) as info:
        for _ in range(300):
            arm.send_velocity(np.deg2rad([0, 20, 0, 0, 0, 0]))
            arm.clock.sleep(0.01)
    assert info.value.reason == "workspace" and info.value.exit_code == 5
    assert arm.erase_count >= 1 and not arm.received[-1][1].any()
    # measured once the arm is at rest: the box check looks one cycle ahead, so the arm
    # coasts its braking distance (a few mm at 20 deg/s) past the face
    assert info.value.stop_check["at_rest"] is True
    assert arm.tool_pose()[2, 3] >= z - 0.01 - 0.005
    with pytest.raises(DriverFault):
        arm.send_velocity(np.zeros(6))  # latched until cleared
    arm.clear_fault()
    assert arm.fault is None
    arm.close()


def test_tracking_error_stops_the_arm():
    # a sluggish arm (1 s time constant) falls behind the plan
    arm = make_arm(mock=dict(time_constant_s=1.0))
    with pytest.raises(MotionFault) as info:
        arm.execute(move(arm, [0, 0, 0, 40, 0, 0], scale=1.0))
    assert info.value.reason == "tracking"
    assert "joint 4" in str(info.value)
    assert info.value.log is not None and info.value.log.status == "fault"
    assert arm.erase_count >= 1
    arm.close()


def test_joint_error_stops_the_arm():
    arm = make_arm(faults=dict(joint_error_after_commands=30, joint_error_joint=3))
    with pytest.raises(MotionFault) as info:
        arm.execute(move(arm, [10, 10, 10, 10, 10, 10]))
    err = info.value
    assert err.reason == "joint_fault" and "joint 3 error" in str(err)
    assert 30 <= int((err.log.phase != 2).sum()) <= 33
    assert arm.stop_count >= 1 and not arm.received[-1][1].any()
    arm.close()


def _set_moving(arm, speed_deg_s: float, cycles: int) -> None:
    """The mock arm's joint 1 moving at ``speed_deg_s``, still commanded so for ``cycles``
    ticks (a stop that left it rebounding, a squeeze that nudges it)."""
    with arm._io:
        arm._qd[0] = np.deg2rad(speed_deg_s)
        arm._fifo.extend(np.eye(6)[0] * np.deg2rad(speed_deg_s) for _ in range(cycles))


def test_execute_waits_for_a_settling_arm_before_the_start_check(arm):
    _set_moving(arm, 5.0, 20)  # moves for 0.2 s more, then settles
    traj = move(arm, [0, 0, 0, 0, 0, 5])
    log = arm.execute(traj)
    assert log.status == "completed"
    assert 0.15 <= arm.last_rest_wait_s <= arm.limits.rest_timeout_s


def test_execute_refuses_an_arm_that_keeps_moving(arm):
    _set_moving(arm, 5.0, 500)  # still moving after the 1 s wait
    traj = move(arm, [0, 0, 0, 0, 0, 5])
    before = arm.commands_received
    with pytest.raises((AccelerationLimitRefusal, StartStateRefusal)) as info:
        arm.execute(traj)
    assert info.value.exit_code == 4
    assert arm.commands_received == before
    assert arm.last_rest_wait_s >= arm.limits.rest_timeout_s - 0.02
