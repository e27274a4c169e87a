"""A grasp that closes on nothing: execute_plan stops before the held motion, and the
withdrawal runs the plan's reach and approach back to its start."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from run_helpers import FollowingArm, line_trajectory

from yoeo_robot.planning.planner import Segment, withdrawal
from yoeo_robot.run.execute import (
    EmptyGrasp,
    GraspCheck,
    OffCentreGrasp,
    execute_plan,
    grasp_verdict,
)


def _line(q0, q1):
    return line_trajectory(q0, q1, 51)


class _Arm(FollowingArm):
    """Follows every move exactly; its fingers close fully unless ``holds``."""

    def __init__(self, holds: bool, senses: bool = True):
        super().__init__(senses)
        self.holds = holds

    def close_gripper(self, mode="force"):
        closure = [0.8, 0.85, 0.8] if self.holds else [1.0, 1.0, 0.9995]
        return SimpleNamespace(closure=closure, contact=self.holds, mode=mode)

    def open_gripper(self, closure=0.0):
        return SimpleNamespace(closure=[closure] * 3, contact=False, mode="position")


A, B, C, D = (np.full(6, v) for v in (0.0, 0.1, 0.2, 0.3))


def _plan():
    return SimpleNamespace(
        segments=(
            Segment("gripper", "prepare", "", command="open", closure=0.7),
            Segment("move", "approach", "", _line(A, B), phase="approach"),
            Segment("move", "reach", "", _line(B, C), phase="contact", guarded=True),
            Segment("gripper", "grasp", "", command="close"),
            Segment("move", "motion", "", _line(C, D), phase="contact", compliant=True),
            Segment("gripper", "release", "", command="open", closure=0.7),
        )
    )


def test_an_empty_grasp_stops_before_the_held_motion():
    arm, plan, runs = _Arm(holds=False), _plan(), []
    with pytest.raises(EmptyGrasp, match="closed on nothing"):
        execute_plan(arm, plan, runs, grasp_check=GraspCheck())
    assert [r.name for r in runs] == ["prepare", "approach", "reach", "grasp"]
    assert runs[-1].status == "empty" and runs[-1].gripper["contact"] is False
    assert len(arm.given) == 2  # the motion was never sent


@pytest.mark.parametrize(
    ("holds", "senses", "check"), [(True, True, True), (False, False, True), (False, True, False)]
)
def test_a_held_part_a_hand_that_senses_nothing_or_no_check_goes_on(holds, senses, check):
    arm, plan, runs = _Arm(holds=holds, senses=senses), _plan(), []
    execute_plan(arm, plan, runs, grasp_check=GraspCheck() if check else None)
    assert [r.status for r in runs] == ["completed"] * 6


def test_the_withdrawal_goes_back_along_the_reach_and_the_approach():
    plan = _plan()
    back = withdrawal(plan)
    assert [(s.kind, s.name) for s in back] == [
        ("gripper", "let_go"),
        ("move", "withdraw"),
        ("move", "return"),
    ]
    assert back[0].command == "open" and back[0].closure == 0.7  # the plan's pre-shape
    reach, approach = plan.segments[2].trajectory, plan.segments[1].trajectory
    np.testing.assert_allclose(back[1].trajectory.q, reach.q[::-1])
    np.testing.assert_allclose(back[1].trajectory.qd, -reach.qd[::-1])
    np.testing.assert_allclose(back[2].trajectory.q[-1], approach.q[0])
    assert not back[1].compliant and not back[1].guarded
    # run on from the empty grasp, with later indices: the arm ends where the plan started
    arm, runs = _Arm(holds=False), []
    with pytest.raises(EmptyGrasp):
        execute_plan(arm, plan, runs, grasp_check=GraspCheck())
    execute_plan(arm, plan, runs, segments=back)
    assert [r.index for r in runs] == list(range(7))
    np.testing.assert_allclose(arm.q, A)


def _fingers(*closure):
    return {"closure": list(closure), "contact": any(c < 0.999 for c in closure), "mode": "force"}


@pytest.mark.parametrize(
    ("closure", "check", "verdict"),
    [
        ((1.0, 1.0, 1.0), GraspCheck(), EmptyGrasp),
        ((0.8, 1.0, 1.0), GraspCheck(), None),  # a cage: a pull draws the part onto it
        ((0.8, 1.0, 1.0), GraspCheck(hold_fingers=2), EmptyGrasp),  # a twist needs two
        ((0.8, 1.0, 0.85), GraspCheck(hold_fingers=2), None),
        ((0.8, 0.9, 0.85), GraspCheck(hold_fingers=3, recentre=True), None),
        ((0.8, 1.0, 0.85), GraspCheck(hold_fingers=2, recentre=True), OffCentreGrasp),
        ((0.8, 0.85, 1.0), GraspCheck(hold_fingers=2, recentre=True), OffCentreGrasp),
        ((1.0, 0.8, 0.85), GraspCheck(hold_fingers=2, recentre=True), None),  # finger 1: no side
        ((0.8, 1.0), GraspCheck(hold_fingers=3), EmptyGrasp),  # a two-finger hand: both needed
        ((0.8, 0.9), GraspCheck(hold_fingers=3, recentre=True), None),
    ],
)
def test_the_fingers_say_whether_a_grasp_holds(closure, check, verdict):
    out = grasp_verdict(_fingers(*closure), check)
    assert (out is None) if verdict is None else isinstance(out, verdict)


def test_the_part_lies_on_the_side_of_the_finger_that_stopped():
    """Finger 2 (at the tool's -y) closed past the part: it lies toward +y; finger 3: -y."""
    assert grasp_verdict(_fingers(0.8, 1.0, 0.85), GraspCheck(2, True)).toward_y == 1.0
    assert grasp_verdict(_fingers(0.8, 0.85, 1.0), GraspCheck(2, True)).toward_y == -1.0


def test_an_off_centre_grasp_stops_before_the_motion():
    class _TwoFingers(_Arm):
        def close_gripper(self, mode="force"):
            return SimpleNamespace(closure=[0.8, 1.0, 0.85], contact=True, mode=mode)

    arm, plan, runs = _TwoFingers(holds=True), _plan(), []
    with pytest.raises(OffCentreGrasp, match="finger 2 closed past the part"):
        execute_plan(arm, plan, runs, grasp_check=GraspCheck(hold_fingers=2, recentre=True))
    assert runs[-1].status == "off_centre" and len(arm.given) == 2


def test_the_second_grasp_moves_half_as_far_back_when_the_first_overshot():
    from yoeo_robot.run.pipeline import recentre_step

    assert recentre_step(0.006, [1.0]) == pytest.approx(0.006)
    assert recentre_step(0.006, [1.0, -1.0]) == pytest.approx(-0.003)
    assert recentre_step(0.006, [-1.0, -1.0]) == pytest.approx(-0.006)
