"""execute_plan carries where a force-aware move left the arm into the next move."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from yoeo_robot.drivers.config import ComplianceConfig, ContactGuardConfig, ControlConfig
from yoeo_robot.planning.planner import Segment
from yoeo_robot.run.execute import execute_plan
from yoeo_robot.trajectory import JointTrajectory


def _line(q0, q1, n=101):
    t = np.linspace(0.0, 1.0, n)
    q = np.asarray(q0) + np.outer(t, np.asarray(q1) - np.asarray(q0))
    qd = np.tile(np.asarray(q1) - np.asarray(q0), (n, 1))
    return JointTrajectory(t=t, q=q, qd=qd, qdd=np.zeros_like(q))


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
