"""The simulated check of the door, button and knob tasks, on synthetic executed logs.

Each log is a tool path made here around a true procedural object (its grasp on the true
feature, its motion about or along the true joint), so each criterion can be met or missed
on purpose.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yoeo_robot.capture.sim import make_sim_scene
from yoeo_robot.geometry import make_T, rotation_about
from yoeo_robot.parts import CLASS_IDS
from yoeo_robot.planning.task import known_tasks, load_task
from yoeo_robot.sim.world import default_world
from yoeo_robot.simcheck import (
    BUTTON_PRESS_M,
    CRITERIA,
    ExecutedSegment,
    check_in_sim,
    grasp_feature_distance,
)

REPO_TASKS = Path(__file__).resolve().parents[1] / "tasks"
UNSHIPPED_TASKS = Path(__file__).resolve().parents[1] / "unshipped_tasks"


def pose_fk(q: np.ndarray) -> np.ndarray:
    """A stand-in kinematics: the 'joint vector' is the tool position and rotation vector."""
    q = np.asarray(q, dtype=float)
    return make_T(Rotation.from_rotvec(q[3:6]).as_matrix(), q[:3])


def _q(positions: np.ndarray, rotations: list[np.ndarray] | None = None) -> np.ndarray:
    positions = np.atleast_2d(positions)
    if rotations is None:
        rotations = [np.eye(3)] * len(positions)
    rotvecs = np.array([Rotation.from_matrix(R).as_rotvec() for R in rotations])
    return np.hstack([positions, rotvecs])


def _segments(reach: np.ndarray, motion: np.ndarray, *, fist: bool = False, closed=True):
    """approach, reach, (grasp), motion, release: a fist closes at ``prepare``."""
    segs = [ExecutedSegment("prepare", "gripper", closure=np.full(3, 1.0 if fist else 0.0))]
    segs.append(ExecutedSegment("approach", "move", np.zeros((2, 6))))
    segs.append(ExecutedSegment("reach", "move", reach))
    if not fist:
        segs.append(ExecutedSegment("grasp", "gripper", closure=np.full(3, 1.0 if closed else 0)))
    segs.append(ExecutedSegment("motion", "move", motion))
    return segs


@pytest.fixture(scope="module")
def world():
    return default_world(0)


def _scene(world, seed: int, name: str, travel: float | None = None):
    return make_sim_scene(seed, CLASS_IDS[name], world=world, required_travel=travel)[1]


def _point(placed, k: int, local) -> np.ndarray:
    T = placed.base_T_part(k)
    return T[:3, :3] @ np.asarray(local, dtype=float) + T[:3, 3]


# ----------------------------------------------------------------------------- criteria


@pytest.mark.parametrize("folder", [REPO_TASKS, UNSHIPPED_TASKS])
def test_every_task_has_a_check_at_90_percent_of_its_motion(folder):
    names = known_tasks(folder)
    assert names, folder
    for name in names:
        task = load_task(name, folder)
        criteria = CRITERIA.get(task.target_class)
        assert criteria is not None, f"task {name} has no simulated check"
        motion = task.motion
        commanded = (
            motion.distance_m if motion.type == "line" else float(np.radians(motion.angle_deg))
        )
        assert criteria.min_motion == pytest.approx(0.9 * commanded, rel=1e-9), name


def test_the_button_press_is_the_tasks():
    assert load_task("slider_button", UNSHIPPED_TASKS).motion.distance_m == BUTTON_PRESS_M


def test_the_three_first_classes_keep_their_thresholds():
    drawer, lid, handle = (CRITERIA[c] for c in ("slider_drawer", "hinge_lid", "hinge_handle"))
    assert (drawer.feature, drawer.grasp_tolerance_m, drawer.min_motion) == (
        "handle_or_front_edge",
        0.02,
        0.18,
    )
    assert lid.min_motion == pytest.approx(np.radians(45.0)) and lid.grasp_tolerance_m == 0.03
    assert handle.min_motion == pytest.approx(np.radians(27.0)) and handle.feature == "apex"
    assert {drawer.drive, lid.drive, handle.drive} == {"follow"}


# ------------------------------------------------------------------------------ door


@pytest.fixture(scope="module")
def door(world):
    return _scene(world, 3, "hinge_door", float(np.radians(45.0)))


def _door_path(placed, local_grasp, degrees: float, n: int = 40):
    k = placed.target_part
    grasp = _point(placed, k, local_grasp)
    origin, axis = placed.joint_axis_base(k)
    lo, hi = placed.obj.parts[k].joint.lower, placed.obj.parts[k].joint.upper
    sense = 1.0 if hi > 0 else -1.0  # opening: toward the open limit
    assert max(abs(lo), abs(hi)) > np.radians(45.0)
    angles = sense * np.radians(np.linspace(0.0, degrees, n))
    path = np.array([rotation_about(axis, a) @ (grasp - origin) + origin for a in angles])
    return k, grasp, path


def test_a_door_opened_by_its_free_edge_passes(door):
    ey = door.obj.parts[door.target_part].extents[1]
    k, grasp, path = _door_path(door, [0.0, ey / 2, 0.0], 45.0)
    check = check_in_sim("hinge_door", door, _segments(_q([grasp, grasp]), _q(path)), pose_fk)
    assert check.success, check.message
    assert check.part_index == k and check.grasp_error_m < 1e-9
    assert np.degrees(check.motion) == pytest.approx(45.0, abs=0.01)
    assert check.deviation_m < 1e-9 and door.obj.joint_states[k] == 0.0


def test_a_door_opened_by_its_handle_passes_and_short_or_wide_fails(door):
    obj, k = door.obj, door.target_part
    handles = [j for j in obj.descendants(k) if obj.parts[j].class_id in (1, 2)]
    if handles:
        centre = door.base_T_part(handles[0])[:3, 3]
        assert grasp_feature_distance(door, k, "handle_or_free_edge", centre) == 0.0
    ey = obj.parts[k].extents[1]
    _, grasp, short = _door_path(door, [0.0, ey / 2, 0.0], 35.0)
    check = check_in_sim("hinge_door", door, _segments(_q([grasp, grasp]), _q(short)), pose_fk)
    assert not check.success and "needs 40.5 deg" in check.message
    # the same arc 5 cm further from the hinge: the hand left the door's arc
    _, _, path = _door_path(door, [0.0, ey / 2, 0.0], 45.0)
    origin, axis = door.joint_axis_base(k)
    out = np.array([p + 0.05 * _radial(p, origin, axis) * (i / 39) for i, p in enumerate(path)])
    check = check_in_sim("hinge_door", door, _segments(_q([grasp, grasp]), _q(out)), pose_fk)
    assert not check.success and "radial deviation 5.0 cm" in check.message
    # the grasp 5 cm in from the free edge, on the door's face
    inside = _point(door, k, [0.0, ey / 2 - 0.05, 0.0])
    check = check_in_sim("hinge_door", door, _segments(_q([inside] * 2), _q(path)), pose_fk)
    if not handles or grasp_feature_distance(door, k, "handle_or_free_edge", inside) > 0.03:
        assert not check.success and "free edge" in check.message


def _radial(p, origin, axis):
    axis = np.asarray(axis) / np.linalg.norm(axis)
    r = p - origin
    r = r - (r @ axis) * axis
    return r / np.linalg.norm(r)


def test_a_door_with_the_gripper_open_does_not_move(door):
    ey = door.obj.parts[door.target_part].extents[1]
    _, grasp, path = _door_path(door, [0.0, ey / 2, 0.0], 45.0)
    segs = _segments(_q([grasp, grasp]), _q(path), closed=False)
    check = check_in_sim("hinge_door", door, segs, pose_fk)
    assert not check.success and "not closed" in check.message and check.motion == 0.0


# ----------------------------------------------------------------------------- button


@pytest.fixture(scope="module")
def button(world):
    return _scene(world, 0, "slider_button", CRITERIA["slider_button"].min_motion / 0.9)


def _press(placed, depth_m: float, *, across_m: float = 0.0, stop_short_m: float = 0.0):
    k = placed.target_part
    ez = placed.obj.parts[k].extents[2]
    face = _point(placed, k, [across_m, 0.0, ez / 2 + stop_short_m])
    _, axis = placed.joint_axis_base(k)
    axis = np.asarray(axis) / np.linalg.norm(axis)
    path = face + np.outer(np.linspace(0.0, depth_m, 20), axis)
    return k, face, path


def test_a_fist_pressing_the_button_face_passes(button):
    press = CRITERIA["slider_button"].min_motion / 0.9
    k, face, path = _press(button, press)
    segs = _segments(_q([face - 0.05 * _axis(button, k), face]), _q(path), fist=True)
    check = check_in_sim("slider_button", button, segs, pose_fk)
    assert check.success, check.message
    assert check.joint_type == "prismatic" and check.grasp_error_m < 1e-9
    assert check.motion == pytest.approx(press, abs=1e-9)
    assert button.obj.joint_states[k] == 0.0


def _axis(placed, k):
    _, axis = placed.joint_axis_base(k)
    return np.asarray(axis) / np.linalg.norm(axis)


def test_button_failures_name_the_criterion(button):
    press = CRITERIA["slider_button"].min_motion / 0.9
    # the press stops 2 mm short of the true face: the button moved only 1 mm
    _, face, path = _press(button, press, stop_short_m=0.002)
    check = check_in_sim("slider_button", button, _segments(_q([face]), _q(path), fist=True),
                         pose_fk)  # fmt: skip
    assert not check.success and "needs 0.0027 m" in check.message
    assert check.motion == pytest.approx(press - 0.002, abs=1e-9)
    # an open hand presses nothing
    _, face, path = _press(button, press)
    check = check_in_sim("slider_button", button, _segments(_q([face]), _q(path)), pose_fk)
    assert not check.success and "fist was not closed" in check.message
    # 2 cm beside the button's centre
    _, face, path = _press(button, press, across_m=0.02)
    check = check_in_sim("slider_button", button, _segments(_q([face]), _q(path), fist=True),
                         pose_fk)  # fmt: skip
    assert not check.success and "face centre" in check.message
    assert check.grasp_error_m == pytest.approx(0.02, abs=1e-9)


# ------------------------------------------------------------------------------ knob


@pytest.fixture(scope="module")
def knob(world):
    return _scene(world, 0, "hinge_knob", float(np.radians(90.0)))


def _twist(placed, degrees: float, *, about=None, n: int = 40):
    """The hand at the knob's centre, its z along the knob's axis (inward), turned about
    ``about`` (a base-frame axis through the centre; default the knob's own)."""
    k = placed.target_part
    T = placed.base_T_part(k)
    centre = T[:3, 3]
    _, axis = placed.joint_axis_base(k)
    axis = np.asarray(axis) / np.linalg.norm(axis)
    R0 = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # tool z = -knob z (toward the face)
    turn = axis if about is None else np.asarray(about) / np.linalg.norm(about)
    angles = np.radians(np.linspace(0.0, degrees, n))
    rotations = [rotation_about(turn, a) @ R0 for a in angles]
    return k, centre, R0, rotations, axis


def test_a_knob_turned_in_the_hand_passes(knob):
    k, centre, R0, rotations, _ = _twist(knob, 90.0)
    reach = _q([centre, centre], [R0, R0])
    motion = _q(np.tile(centre, (len(rotations), 1)), rotations)
    check = check_in_sim("hinge_knob", knob, _segments(reach, motion), pose_fk)
    assert check.success, check.message
    assert check.joint_type == "revolute" and check.part_index == k
    assert np.degrees(check.motion) == pytest.approx(90.0, abs=0.01)
    assert check.deviation_m < 1e-9 and knob.obj.joint_states[k] == 0.0


def test_knob_failures_name_the_criterion(knob):
    _, centre, R0, backward, axis = _twist(knob, -90.0)
    reach = _q([centre], [R0])

    def still(rotations):
        return _q(np.tile(centre, (len(rotations), 1)), rotations)

    # turned the wrong way: against the joint's lower limit
    check = check_in_sim("hinge_knob", knob, _segments(reach, still(backward)), pose_fk)
    assert not check.success and "(joint limit)" in check.message
    # turned 60 deg only
    short = _twist(knob, 60.0)[3]
    check = check_in_sim("hinge_knob", knob, _segments(reach, still(short)), pose_fk)
    assert not check.success and "needs 81 deg" in check.message
    # the hand wandering 2 cm across the axis while turning
    side = np.cross(axis, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    full = _twist(knob, 90.0)[3]
    drift = centre + np.outer(np.linspace(0.0, 0.02, len(full)), side)
    check = check_in_sim("hinge_knob", knob, _segments(reach, _q(drift, full)), pose_fk)
    assert not check.success and "off-axis deviation 2.0 cm" in check.message
    # grasped 2 cm off the knob's axis
    off = centre + 0.02 * side
    segs = _segments(_q([off], [R0]), _q(np.tile(off, (len(full), 1)), full))
    check = check_in_sim("hinge_knob", knob, segs, pose_fk)
    assert not check.success and "true axis" in check.message
    assert check.grasp_error_m == pytest.approx(0.02, abs=1e-9)


def test_a_knob_rotation_about_another_axis_is_not_a_turn(knob):
    """Tilting the hand 90 deg about an axis across the knob turns it by nothing."""
    _, centre, R0, _, axis = _twist(knob, 90.0)
    across = np.cross(axis, [0.0, 0.0, 1.0])
    _, _, _, rotations, _ = _twist(knob, 90.0, about=across)
    motion = _q(np.tile(centre, (len(rotations), 1)), rotations)
    check = check_in_sim("hinge_knob", knob, _segments(_q([centre], [R0]), motion), pose_fk)
    assert not check.success and np.degrees(check.motion) < 1.0
