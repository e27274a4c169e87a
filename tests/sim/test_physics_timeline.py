"""The physics run's timeline, tick by tick, and its picture.

The scene is test_physics.py's hand-built cabinet (a drawer with a round knob) and its
scripted knob grasp; the hand is driven tick by tick so the recorder samples every tick.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_physics import _cabinet_with_drawer, _knob_grasp, _place, _world_at_pregrasp

from yoeo_robot.errors import InputError
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.sim.physics import scripted
from yoeo_robot.sim.physics.timeline import TimelineRecorder

PULL_M = 0.1


@pytest.fixture(scope="module")
def robot():
    return load_robot("j2n6s300")


def _approach(world, recorder, grasp) -> float:
    """Move the hand from its pre-grasp onto the grasp (sampling every tick); returns the
    simulated time it got there [s]."""
    start = world.tool_pose()
    path = scripted.translate(start, grasp[:3, 3] - start[:3, 3], 1.25)
    scripted.follow_path(world, path, 1.55, on_tick=lambda w: recorder.sample())
    return world.time_s


@pytest.fixture(scope="module")
def pulled(robot):
    """Grasp the knob, close, pull the drawer 10 cm: the recorder and the phases' times."""
    placed = _place(_cabinet_with_drawer(), 0.8)
    grasp = _knob_grasp(placed, 1)
    world = _world_at_pregrasp(robot, placed, grasp)
    recorder = TimelineRecorder(world, 0)
    recorder.mark("before grasp")
    arrived = _approach(world, recorder, grasp)
    world.close_fingers()
    for _ in range(100):
        world.step(0.01)
        recorder.sample()
    recorder.mark("at grasp")
    pull_start = world.time_s
    pull = scripted.translate(world.tool_pose(), placed.facing_base * PULL_M, 2.0)
    scripted.follow_path(world, pull, 2.3, on_tick=lambda w: recorder.sample())
    return world, placed, recorder, arrived, pull_start


def test_timeline_follows_the_grasp_and_the_pull(pulled):
    world, _, recorder, arrived, pull_start = pulled
    tl = recorder.timeline()
    assert tl.joint_type == "prismatic" and tl.part_index == 0
    assert len(tl) == round(world.time_s / 0.01)  # one sample per 10 ms tick
    np.testing.assert_allclose(np.diff(tl.t_s), 0.01, atol=1e-9)
    t = tl.t_s
    before, closing, pulling = t <= arrived, (t > arrived) & (t <= pull_start), t > pull_start
    # no finger on the drawer before the hand gets there; nothing pushed it either
    assert not tl.finger_on_part[before].any()
    assert tl.finger_force_n[before].max() == 0.0
    assert np.abs(tl.part_joint[before]).max() < 1e-6
    # closed on the knob (the drawer's child): held through the pull
    assert tl.finger_on_part[closing][-20:].all()
    assert tl.finger_force_n[closing][-20:].min() > 1.0
    assert tl.finger_on_part[pulling].mean() > 0.8
    assert tl.finger_on_part[pulling][-100:].all()
    # the drawer rises with the pull, to the world's own reading
    q = tl.part_joint[pulling]
    assert abs(q[0]) < 2e-3
    assert q[-1] > 0.7 * PULL_M
    assert q[-1] == pytest.approx(world.object_joint(0))
    assert tl.hand_on_object_n[pulling].max() > 1.0
    assert 0.0 < tl.arm_torque_ratio.max() <= 1.0 + 1e-9
    # the sum of the fingers' forces is the world's reading
    assert tl.finger_force_n[-1] == pytest.approx(world.finger_force_n(), rel=1e-9, abs=1e-9)


def test_marks_summary_dict_and_csv(pulled, tmp_path):
    world, _, recorder, _, pull_start = pulled
    tl = recorder.timeline()
    assert [m.name for m in tl.marks] == ["before grasp", "at grasp", "end"]
    at_grasp = tl.mark("at grasp")
    assert at_grasp.t_s == pytest.approx(pull_start)
    assert at_grasp.state["qpos"].shape == (world.model.nq,)
    assert tl.mark("end").state["qpos"] == pytest.approx(world.data.qpos)
    with pytest.raises(InputError, match="no moment 'lift'"):
        tl.mark("lift")
    summary = tl.summary()
    assert summary["joint_end"] == pytest.approx(world.object_joint(0), abs=1e-6)
    assert summary["first_finger_on_part_s"] > tl.marks[0].t_s
    assert summary["peak_finger_force_n"] == pytest.approx(tl.finger_force_n.max(), abs=1e-3)
    data = json.loads(json.dumps(tl.to_dict()))
    assert len(data["t_s"]) == len(tl) and data["finger_on_part"][-1] is True
    assert data["marks"][1]["name"] == "at grasp"
    rows = tl.write_csv(tmp_path / "timeline.csv").read_text().splitlines()
    assert rows[0].split(",")[:2] == ["t_s", "part_joint_m"]
    assert len(rows) == len(tl) + 1


def test_recorder_without_a_part_and_bad_part():
    from yoeo_robot.sim.physics.world import PhysicsWorld

    world = PhysicsWorld.build()
    recorder = TimelineRecorder(world, None)
    world.step(0.05)
    recorder.sample()
    tl = recorder.timeline()
    assert tl.joint_type == "fixed" and tl.part_joint.tolist() == [0.0]
    assert not tl.finger_on_part.any()
    with pytest.raises(InputError, match="out of range"):
        TimelineRecorder(world, 0)


def test_draw_physical_run_writes_the_picture_and_restores_the_world(robot, tmp_path):
    from matplotlib.image import imread

    from yoeo_robot.sim.physics.pictures import FIGURE_SIZE_IN, draw_physical_run
    from yoeo_robot.sim.world import default_world

    placed = _place(_cabinet_with_drawer(), 0.8)
    grasp = _knob_grasp(placed, 1)
    world = _world_at_pregrasp(robot, placed, grasp)
    recorder = TimelineRecorder(world, 0)
    recorder.mark("before grasp")
    arrived = _approach(world, recorder, grasp)
    recorder.mark("at grasp")
    world.close_fingers()
    for _ in range(30):
        world.step(0.01)
        recorder.sample()
    tl = recorder.timeline()
    state = world.state()
    path = draw_physical_run(
        tmp_path / "run.png",
        default_world(0),
        world,
        placed,
        tl,
        threshold=0.18,
        segments=[("approach", 0.0), ("close", arrived)],
    )
    image = imread(path)
    assert image.shape[:2] == (round(FIGURE_SIZE_IN[1] * 100), round(FIGURE_SIZE_IN[0] * 100))
    assert image[..., :3].std() > 0.05  # not a blank canvas
    np.testing.assert_array_equal(world.state(), state)  # the world was put back
    with pytest.raises(InputError, match="no moment"):
        draw_physical_run(tmp_path / "x.png", default_world(0), world, placed, tl, moments=["x"])
