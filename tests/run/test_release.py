"""A release whose fingers stay wedged on the part: the hand opens fully, then back to its
pre-shape, before the back-off moves the arm."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from run_helpers import FollowingArm, line_trajectory

from yoeo_robot.drivers.errors import DriverFault
from yoeo_robot.planning.planner import Segment
from yoeo_robot.run.execute import HELD_SHORT, execute_plan


class _Arm(FollowingArm):
    """Follows every move; two fingers stay wedged at 0.92 on an opening to the pre-shape
    until the hand has opened fully once (or, ``stuck``, whatever it is told)."""

    def __init__(self, senses=True, stuck=False, full_open_times_out=False):
        super().__init__(senses)
        self.stuck = stuck
        self.full_open_times_out = full_open_times_out
        self.freed = False
        self.events = []

    def execute(self, trajectory, *, compliance=None, guard=None):
        self.events.append(("move", None))
        return super().execute(trajectory, compliance=compliance, guard=guard)

    def close_gripper(self, mode="force"):
        self.events.append(("close", None))
        return SimpleNamespace(closure=[0.83, 0.95, 0.95], contact=True, mode=mode)

    def open_gripper(self, closure=0.0, timeout_s=None):
        self.events.append(("open", closure))
        if closure == 0.0 and self.full_open_times_out:
            raise DriverFault("fingers did not settle within 1.0 s")
        if closure == 0.0 and not self.stuck:
            self.freed = True
        wedged = 0.92 if not self.freed else closure
        return SimpleNamespace(closure=[closure, wedged, wedged], contact=False, mode="position")


def _plan():
    a, b, c = (np.full(6, v) for v in (0.0, 0.1, 0.2))
    return SimpleNamespace(
        segments=(
            Segment("gripper", "grasp", "", command="close"),
            Segment("move", "motion", "", line_trajectory(a, b, 51), compliant=True),
            Segment("gripper", "release", "", command="open", closure=0.7),
            Segment("move", "back_off", "", line_trajectory(b, c, 51)),
        )
    )


def test_wedged_fingers_are_freed_before_the_back_off():
    arm, runs = _Arm(), []
    execute_plan(arm, _plan(), runs)
    release = next(r for r in runs if r.name == "release")
    assert release.extra["held_short"] == [0.7, 0.92, 0.92]
    assert release.gripper["closure"] == [0.7, 0.7, 0.7]
    # open to the pre-shape, fully, back to the pre-shape; only then the back-off
    assert arm.events[2:] == [("open", 0.7), ("open", 0.0), ("open", 0.7), ("move", None)]
    assert 0.92 - 0.7 > HELD_SHORT


@pytest.mark.parametrize("full_open_times_out", [False, True])
def test_fingers_that_stay_wedged_are_reported_and_the_run_goes_on(full_open_times_out):
    arm, runs = _Arm(stuck=True, full_open_times_out=full_open_times_out), []
    execute_plan(arm, _plan(), runs)
    release = next(r for r in runs if r.name == "release")
    assert release.status == "completed"
    assert release.gripper["closure"] == [0.7, 0.92, 0.92]
    assert [r.name for r in runs][-1] == "back_off"


def test_an_arm_without_finger_sensing_opens_once():
    arm, runs = _Arm(senses=False), []
    execute_plan(arm, _plan(), runs)
    assert [e for e in arm.events if e[0] == "open"] == [("open", 0.7)]
    assert "held_short" not in next(r for r in runs if r.name == "release").extra
