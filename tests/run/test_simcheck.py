"""The simulated check on tool paths it generates around a true articulated object."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.capture.sim import make_sim_scene
from yoeo_robot.geometry import make_T, rotation_about
from yoeo_robot.parts import CLASS_IDS
from yoeo_robot.sim.world import default_world
from yoeo_robot.simcheck import ExecutedSegment, check_in_sim, grasp_feature_distance


def point_fk(q: np.ndarray) -> np.ndarray:
    """A stand-in kinematics for the check: the 'joint vector' is the tool position."""
    return make_T(None, np.asarray(q)[:3])


def _segments(grasp: np.ndarray, path: np.ndarray, closure: float = 1.0) -> list:
    pad = np.zeros((len(path), 3))
    return [
        ExecutedSegment("approach", "move", np.zeros((2, 6))),
        ExecutedSegment("reach", "move", np.hstack([[grasp, grasp], np.zeros((2, 3))])),
        ExecutedSegment("grasp", "gripper", closure=np.full(3, closure)),
        ExecutedSegment("motion", "move", np.hstack([path, pad])),
        ExecutedSegment("release", "gripper", closure=np.zeros(3)),
    ]


@pytest.fixture(scope="module")
def world():
    return default_world(0)


@pytest.fixture(scope="module")
def drawer(world):
    return make_sim_scene(0, CLASS_IDS["slider_drawer"], world=world, required_travel=0.2)[1]


def _drawer_grasp(placed):
    k = placed.target_part
    T = placed.base_T_part(k)
    _, ey, ez = placed.obj.parts[k].extents
    top_edge = T[:3, :3] @ np.array([0.0, ey / 2, ez / 2]) + T[:3, 3]
    _, axis = placed.joint_axis_base(k)
    return k, top_edge, np.asarray(axis) / np.linalg.norm(axis)


def test_a_straight_pull_of_the_front_edge_passes(drawer):
    k, grasp, axis = _drawer_grasp(drawer)
    path = grasp + np.outer(np.linspace(0, 0.2, 50), axis)
    check = check_in_sim("slider_drawer", drawer, _segments(grasp, path), point_fk)
    assert check.success, check.message
    assert check.part_index == k and check.grasp_error_m < 1e-6
    assert check.motion == pytest.approx(0.2, abs=1e-6) and check.deviation_m < 1e-9
    assert drawer.obj.joint_states[k] == 0.0, "the check never moves the true object"


def test_drawer_failures_name_the_criterion(drawer):
    _, grasp, axis = _drawer_grasp(drawer)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    short = grasp + np.outer(np.linspace(0, 0.1, 20), axis)
    assert (
        "needs 0.18 m"
        in check_in_sim("slider_drawer", drawer, _segments(grasp, short), point_fk).message
    )
    sideways = (
        grasp + np.outer(np.linspace(0, 0.2, 20), axis) + np.outer(np.linspace(0, 0.05, 20), side)
    )
    check = check_in_sim("slider_drawer", drawer, _segments(grasp, sideways), point_fk)
    assert not check.success and "lateral deviation 5.0 cm" in check.message
    off = grasp + np.array([0.0, 0.0, 0.05])  # 5 cm above the front edge
    path = off + np.outer(np.linspace(0, 0.2, 20), axis)
    check = check_in_sim("slider_drawer", drawer, _segments(off, path), point_fk)
    assert not check.success and "grasp" in check.message
    open_hand = check_in_sim(
        "slider_drawer", drawer, _segments(grasp, grasp + np.outer([0, 0.2], axis), 0.0), point_fk
    )
    assert not open_hand.success and "not closed" in open_hand.message and open_hand.motion == 0.0


def test_the_drawer_handle_counts_as_a_grasp_feature(drawer):
    obj = drawer.obj
    k = drawer.target_part
    handles = [j for j in obj.descendants(k) if obj.parts[j].class_id in (1, 2)]
    assert handles, "the fixture's drawer has a handle"
    centre = drawer.base_T_part(handles[0])[:3, 3]
    assert grasp_feature_distance(drawer, k, "handle_or_front_edge", centre) == 0.0


def test_a_lid_lifted_on_its_true_hinge(world):
    placed = make_sim_scene(1, CLASS_IDS["hinge_lid"], world=world)[1]
    k = placed.target_part
    T = placed.base_T_part(k)
    ey = placed.obj.parts[k].extents[1]
    edge = T[:3, :3] @ np.array([0.0, ey / 2, 0.0]) + T[:3, 3]
    origin, axis = placed.joint_axis_base(k)
    angles = np.radians(np.linspace(0, 50, 40))
    path = np.array([rotation_about(axis, a) @ (edge - origin) + origin for a in angles])
    check = check_in_sim("hinge_lid", placed, _segments(edge, path), point_fk)
    assert check.success, check.message
    assert np.degrees(check.motion) == pytest.approx(50.0, abs=0.01)
    assert check.deviation_m < 1e-9 and check.to_dict()["motion_deg"] == pytest.approx(50, 0.01)
    wrong = np.array([rotation_about(axis, -a) @ (edge - origin) + origin for a in angles])
    check = check_in_sim("hinge_lid", placed, _segments(edge, wrong), point_fk)
    assert not check.success and "(joint limit)" in check.message


def test_classes_without_criteria(drawer):
    check = check_in_sim("slider_lid", drawer, [], point_fk)
    assert check.success is None and "no simulated check" in check.message


def test_a_bar_inside_the_closed_hand_counts_as_grasped(drawer):
    """A tool point short of the edge along its own axis holds it (the closed fingertips meet
    HAND_GRASP_DEPTH_M ahead); the same distance across the axis does not."""
    from yoeo_robot.simcheck import HAND_GRASP_DEPTH_M, grasp_points

    k, edge, axis = _drawer_grasp(drawer)
    approach = np.array([0.0, 0.0, -1.0])  # from above onto the top edge
    R = np.column_stack([np.cross([0.0, 1.0, 0.0], approach), [0.0, 1.0, 0.0], approach])
    short = make_T(R, edge - 0.025 * approach)
    points = grasp_points("handle_or_front_edge", short)
    assert len(points) > 1
    assert grasp_feature_distance(drawer, k, "handle_or_front_edge", points[-1]) < 0.01
    # measured from the tool point alone, 2.5 cm: over the 2 cm tolerance
    assert grasp_feature_distance(drawer, k, "handle_or_front_edge", short[:3, 3]) > 0.02
    beside = make_T(R, edge + 0.025 * axis)  # 2.5 cm in front of the edge
    near = min(
        grasp_feature_distance(drawer, k, "handle_or_front_edge", p)
        for p in grasp_points("handle_or_front_edge", beside)
    )
    assert near > 0.02
    # a button's face is measured from the tool point only; a knob the hand closes round
    assert len(grasp_points("face_centre", short)) == 1
    assert len(grasp_points("axis", short)) > 1
    assert 0.02 < HAND_GRASP_DEPTH_M < 0.05


def test_the_hand_grasp_depth_is_where_the_closed_fingertips_meet():
    import math

    from yoeo_robot.sim.physics.config import HandPhysics
    from yoeo_robot.simcheck import HAND_GRASP_DEPTH_M

    h = HandPhysics()
    closed = h.open_angle_rad - h.travel_rad
    knuckle = np.asarray(h.knuckles_m[0])
    z = (
        knuckle[2]
        + h.proximal_length_m * math.cos(closed)
        + h.distal_length_m * math.cos(closed - h.distal_bend_rad)
    )
    r = (
        math.hypot(knuckle[0], knuckle[1])
        + h.proximal_length_m * math.sin(closed)
        + h.distal_length_m * math.sin(closed - h.distal_bend_rad)
    )
    assert abs(r) < 0.005, "closed, the fingertips meet on the tool axis"
    assert z == pytest.approx(HAND_GRASP_DEPTH_M, abs=0.003)
