"""execute_plan carries where a force-aware move left the arm into the next move."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from run_helpers import line_trajectory

from yoeo_robot.drivers.config import ComplianceConfig, ContactGuardConfig, ControlConfig
from yoeo_robot.planning.planner import Segment
from yoeo_robot.run.execute import execute_plan
from yoeo_robot.trajectory import JointTrajectory


def _line(q0, q1):
    return line_trajectory(q0, q1, 101)


class _Arm:
    """An arm that ends a guarded move 2 deg short on joint 1 and a compliant one 1 deg off
    on joint 2; records what it was given."""

    def __init__(self):
        self.config = SimpleNamespace(control=ControlConfig())
        self.q = np.zeros(6)
        self.given = []

    def joint_positions(self):
        return self.q.copy()

    def execute(self, trajectory, *, compliance=None, guard=None):
        self.given.append((trajectory, compliance, guard))
        self.q = trajectory.q[-1].copy()
        info = {"active": True}
        if guard is not None:
            self.q[0] -= np.deg2rad(2.0)
        if compliance is not None:
            self.q[1] += np.deg2rad(1.0)
        return SimpleNamespace(
            status="completed",
            compliance=info if compliance is not None else None,
            guard=info if guard is not None else None,
        )

    def close_gripper(self, mode="force"):
        return SimpleNamespace(closure=[1.0] * 3, contact=True, mode=mode)

    def open_gripper(self, closure=0.0):
        return SimpleNamespace(closure=[closure] * 3, contact=False, mode="position")


def _plan():
    a, b, c, d = (np.full(6, v) for v in (0.0, 0.1, 0.2, 0.3))
    return SimpleNamespace(
        segments=[
            Segment("move", "reach", "", _line(a, b), phase="contact", guarded=True),
            Segment("gripper", "grasp", "", command="close"),
            Segment("move", "motion", "", _line(b, c), phase="contact", compliant=True),
            Segment("gripper", "release", "", command="open"),
            Segment("move", "back_off", "", _line(c, d), phase="contact"),
        ]
    )


def test_offsets_are_carried_shifted_through_the_motion_and_faded_after():
    arm = _Arm()
    plan = _plan()
    runs = execute_plan(arm, plan, [])
    (_, c1, g1), (motion, c2, g2), (back_off, c3, g3) = arm.given
    assert isinstance(g1, ContactGuardConfig) and c1 is None
    assert isinstance(c2, ComplianceConfig) and g2 is None
    assert c3 is None and g3 is None
    short = np.deg2rad([-2.0, 0, 0, 0, 0, 0])
    # the held motion keeps the reach's shortfall at every sample
    np.testing.assert_allclose(motion.q - plan.segments[2].trajectory.q, np.tile(short, (101, 1)))
    # the back-off starts where the motion left the arm and ends on its own plan
    left = short + np.deg2rad([0, 1.0, 0, 0, 0, 0])
    np.testing.assert_allclose(back_off.q[0], plan.segments[4].trajectory.q[0] + left)
    np.testing.assert_allclose(back_off.q[-1], plan.segments[4].trajectory.q[-1])
    assert runs[2].extra["start_offset_deg"] == [-2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert [r.status for r in runs] == ["completed"] * 5


def test_nothing_is_carried_without_force_aware_moves():
    arm = _Arm()
    arm.config.control = ControlConfig(
        compliance=ComplianceConfig(enabled=False), guard=ContactGuardConfig(enabled=False)
    )
    plan = _plan()
    execute_plan(arm, plan, [])
    for (given, compliance, guard), seg in zip(
        arm.given, [s for s in plan.segments if s.kind == "move"], strict=True
    ):
        assert compliance is None and guard is None
        assert given is seg.trajectory


def _arc(robot, q0, hinge_point, axis, angle_rad, n=121, dt=0.025):
    """A joint trajectory whose tool turns ``angle_rad`` about the line through
    ``hinge_point`` along ``axis`` (base frame), from ``fk(q0)``, the way a lid's lift does."""
    from scipy.spatial.transform import Rotation

    from yoeo_robot.planning.ik import solve_ik

    T0 = robot.fk(q0)
    qs, q = [], q0
    for s in np.linspace(0.0, 1.0, n):
        M = np.eye(4)
        M[:3, :3] = Rotation.from_rotvec(axis * angle_rad * s).as_matrix()
        M[:3, 3] = hinge_point - M[:3, :3] @ hinge_point
        q = solve_ik(robot, M @ T0, q).q
        qs.append(q)
    q = np.array(qs)
    t = np.arange(n) * dt
    qd = np.gradient(q, dt, axis=0)
    return JointTrajectory(t=t, q=q, qd=qd, qdd=np.gradient(qd, dt, axis=0), dt=dt), T0


def test_a_held_arc_turns_about_the_parts_axis_from_where_the_hand_grasped():
    from yoeo_robot.planning.ik import solve_ik
    from yoeo_robot.planning.robot import load_robot
    from yoeo_robot.run.execute import rebase_held_motion
    from yoeo_robot.trajectory import shift_offset

    robot = load_robot("j2n6s300")
    q0 = robot.home_q + np.deg2rad([10.0, 15.0, -10.0, 5.0, -10.0, 5.0])
    T0 = robot.fk(q0)
    axis = np.array([0.0, 1.0, 0.0])
    hinge = T0[:3, 3] + np.array([0.25, 0.0, 0.0])
    traj, T0 = _arc(robot, q0, hinge, axis, np.deg2rad(50.0))
    # the reach stopped 28 mm short along the tool's approach axis
    Ta = T0.copy()
    Ta[:3, 3] -= 0.028 * T0[:3, 2]
    q_now = solve_ik(robot, Ta, q0).q
    rebased = rebase_held_motion(traj, q_now, robot.fk)
    rel = np.linalg.inv(T0) @ Ta
    worst = worst_shift = 0.0
    for k in range(len(traj)):
        want = robot.fk(traj.q[k]) @ rel
        worst = max(worst, np.linalg.norm(robot.fk(rebased.q[k])[:3, 3] - want[:3, 3]))
        shifted = shift_offset(traj, q_now - q0).q[k]
        worst_shift = max(worst_shift, np.linalg.norm(robot.fk(shifted)[:3, 3] - want[:3, 3]))
    np.testing.assert_allclose(rebased.q[0], q_now, atol=1e-6)
    assert worst < 5e-4  # between the knots the spline stays on the turned path
    assert worst_shift > 0.01  # a constant joint offset does not (this is why it exists)
    # velocities are the rebased positions' own
    np.testing.assert_allclose(
        rebased.qd[1:-1], np.gradient(rebased.q, traj.dt, axis=0)[1:-1], atol=0.02
    )


def test_a_twist_is_held_about_the_hand_a_hinge_about_the_part():
    from scipy.spatial.transform import Rotation

    from yoeo_robot.run.execute import held_motion_frame

    def plan(origin, turn_deg):
        grasp = np.eye(4)
        grasp[:3, 3] = [0.5, 0.0, 0.3]
        end = grasp.copy()
        end[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(turn_deg)]).as_matrix()
        return SimpleNamespace(
            joint_axis=np.array([0.0, 0.0, 1.0]),
            joint_origin=np.asarray(origin, float),
            grasp_pose=grasp,
            motion_poses=np.array([grasp, end]),
        )

    assert held_motion_frame(plan([0.51, 0.0, 0.0], 90.0)) == "hand"  # a knob: axis 1 cm away
    assert held_motion_frame(plan([0.5, 0.25, 0.3], 50.0)) == "part"  # a lid's hinge, 25 cm
    assert held_motion_frame(plan([0.5, 0.0, 0.3], 0.0)) == "part"  # a pull: no turn
    assert held_motion_frame(SimpleNamespace()) == "part"
