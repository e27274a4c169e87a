"""The physical check's verdicts and failure categories, on hand-made timelines."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from yoeo_robot.parts import CLASS_IDS, JointType
from yoeo_robot.sim.physics.judge import FAILURE_KINDS, judge_physical


def _placed(*classes: str):
    kinds = {
        "slider_drawer": JointType.prismatic,
        "slider_button": JointType.prismatic,
        "hinge_lid": JointType.revolute,
        "line_fixed_handle": JointType.fixed,
    }
    parts = [
        SimpleNamespace(class_id=CLASS_IDS[c], joint=SimpleNamespace(joint_type=kinds[c]))
        for c in classes
    ]
    return SimpleNamespace(obj=SimpleNamespace(parts=parts))


def _timeline(on, *, force=10.0, ratio=0.3, dt=0.01):
    on = np.asarray(on, dtype=bool)
    n = len(on)
    return SimpleNamespace(
        t_s=np.arange(n) * dt,
        finger_on_part=on,
        hand_on_object_n=np.full(n, force),
        arm_torque_ratio=np.full(n, ratio),
    )


def _judge(travel, on, *, cls="slider_drawer", aimed=0, **kw):
    placed = _placed(cls, "line_fixed_handle")
    n = len(on)
    stop_reason = kw.pop("stop_reason", None)
    return judge_physical(
        cls,
        placed,
        [0.0, 0.0],
        [travel, 0.0],
        aimed_part=aimed,
        timeline=kw.pop("timeline", _timeline(on, **kw)),
        grasp_closed_s=0.5,
        motion_window_s=(0.6, (n - 1) * 0.01),
        stop_reason=stop_reason,
    )


def test_a_held_drawer_pulled_far_enough_succeeds():
    check = _judge(0.19, [True] * 500)
    assert check.success is True and check.category is None
    assert check.part_index == 0 and check.joint_type == "prismatic"
    assert check.held_share == pytest.approx(1.0)
    assert "19.0 cm" in check.message


def test_short_travel_while_held_is_a_stall():
    check = _judge(0.12, [True] * 500)
    assert (check.success, check.category) == (False, "stalled")


def test_losing_the_part_during_the_motion_is_a_slip():
    on = [True] * 300 + [False] * 200  # the hand lets go 2.4 s into the motion
    check = _judge(0.12, on)
    assert (check.success, check.category) == (False, "slipped")
    # a moment's loss of contact (a finger rolling over an edge) is not a slip
    flicker = [True] * 300 + [False] * 5 + [True] * 195
    assert _judge(0.19, flicker).success is True


def test_nothing_under_the_fingers_when_they_closed_is_a_missed_grasp():
    on = [False] * 500
    check = _judge(0.0, on)
    assert (check.success, check.category) == (False, "missed_grasp")
    assert check.grasped is False


def test_a_cage_that_the_motion_pulls_onto_the_fingers_is_a_grasp():
    # no finger on the part when the hand closed (t = 0.5 s), fingers on it from the
    # motion's first tenth on: held, so a grasp
    on = [False] * 65 + [True] * 435
    check = _judge(0.19, on)
    assert check.grasped is False
    assert check.success is True
    # touched only now and then during the motion: still a missed grasp
    sparse = [False] * 400 + [True] * 100
    assert _judge(0.19, sparse).category == "missed_grasp"


def test_a_hard_contact_is_a_collision_even_when_the_part_moved():
    check = _judge(0.19, [True] * 500, force=400.0)
    assert (check.success, check.category) == (False, "collided")


def test_a_torque_stop_is_over_torque_in_the_motion_and_a_collision_before_it():
    check = _judge(0.01, [True] * 500, stop_reason="torque")
    assert (check.success, check.category) == (False, "over_torque")
    placed = _placed("slider_drawer")
    blocked = judge_physical(
        "slider_drawer", placed, [0.0], [0.0], aimed_part=0, stop_reason="torque"
    )
    assert (blocked.success, blocked.category) == (False, "collided")
    # the contact guard's stop short of the grasp is a strike too
    struck = judge_physical(
        "slider_drawer", placed, [0.0], [0.0], aimed_part=0, stop_reason="contact"
    )
    assert (struck.success, struck.category) == (False, "collided")
    assert "at contact short of the grasp" in struck.message


def test_revolute_parts_are_judged_in_degrees():
    check = _judge(math.radians(46.0), [True] * 500, cls="hinge_lid")
    assert check.success is True and check.motion_deg == pytest.approx(46.0)
    short = _judge(math.radians(40.0), [True] * 500, cls="hinge_lid")
    assert short.category == "stalled" and "45.0 deg" in short.message


def test_a_press_needs_no_hold():
    check = _judge(0.0075, [False] * 500, cls="slider_button", aimed=0)
    # the threshold is the kinematic check's; without one the verdict is None (unchecked)
    from yoeo_robot.simcheck import CRITERIA

    if "slider_button" in CRITERIA:
        assert check.category != "missed_grasp"
    else:
        assert check.success is None


def test_the_part_that_moved_is_the_one_judged():
    placed = _placed("slider_drawer", "slider_drawer")
    check = judge_physical(
        "slider_drawer", placed, [0.0, 0.0], [0.0, 0.2], aimed_part=0, timeline=None
    )
    assert check.part_index == 1 and check.success is True
    still = judge_physical(
        "slider_drawer", placed, [0.0, 0.0], [0.0, 0.0], aimed_part=0, timeline=None
    )
    assert still.part_index == 0 and still.category == "stalled"


def test_every_category_is_documented():
    from yoeo_robot.sim.physics import judge

    for kind in FAILURE_KINDS:
        assert kind in judge.__doc__


def _joint_timeline(joint, on, force):
    n = len(joint)
    return SimpleNamespace(
        t_s=np.arange(n) * 0.01,
        part_joint=np.asarray(joint, dtype=float),
        finger_on_part=np.asarray(on, dtype=bool),
        hand_on_object_n=np.asarray(force, dtype=float),
        arm_torque_ratio=np.full(n, 0.3),
    )


def _lift_then(after_joint, after_on, after_force, *, cls="hinge_lid", lifted=0.87):
    """A part lifted to ``lifted`` by t = 3 s (the motion 0.6-3 s), released by 3.5 s, then
    ``after_joint`` (one value per tick after the release)."""
    joint = list(np.linspace(0.0, lifted, 301)) + [lifted] * 50 + list(after_joint)
    on = [True] * 351 + list(after_on)
    force = [10.0] * 351 + list(after_force)
    placed = _placed(cls, "line_fixed_handle")
    return judge_physical(
        cls,
        placed,
        [0.0, 0.0],
        [joint[-1], 0.0],
        aimed_part=0,
        timeline=_joint_timeline(joint, on, force),
        grasp_closed_s=0.5,
        motion_window_s=(0.6, 3.0),
        released_s=3.5,
    )


def test_a_lid_that_falls_shut_once_let_go_was_lifted():
    # gravity closes a lid at 50 deg once the hand has let go: the lift is what was asked
    fall = np.linspace(0.87, 0.0, 40)
    check = _lift_then(fall, [False] * 40, [0.0] * 40)
    assert check.success is True, check.message
    assert check.joint_end == 0.0 and math.isclose(check.joint_at_motion_end, 0.87)
    assert math.isclose(check.motion_deg, math.degrees(0.87)) and check.pushed_back == 0.0
    assert "once let go" in check.message


def test_a_drawer_the_retreat_pushes_back_is_not_a_success():
    back = np.linspace(0.2, 0.12, 40)
    check = _lift_then(back, [True] * 40, [30.0] * 40, cls="slider_drawer", lifted=0.2)
    assert check.success is False and check.category == "pushed_back"
    assert math.isclose(check.pushed_back, 0.08, abs_tol=1e-9)
    # the same travel lost with nothing touching it (it rolled back by itself) is not the arm's
    alone = _lift_then(back, [False] * 40, [0.0] * 40, cls="slider_drawer", lifted=0.2)
    assert alone.success is True and alone.pushed_back == 0.0


def test_the_travel_judged_is_the_one_at_the_end_of_the_motion():
    # short at the motion's end, yet knocked further afterwards: not a success
    check = _lift_then([0.9] * 10, [False] * 10, [0.0] * 10, lifted=0.5)
    assert check.success is False and check.category == "stalled"
    assert math.isclose(check.joint_at_motion_end, 0.5)
