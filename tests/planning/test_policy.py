"""Target choice, handle detection and grasp frames."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.planning.examples import example
from yoeo_robot.planning.policy import (
    _closing_along_face,
    choose_target,
    find_handle,
    resolve_task_poses,
)
from yoeo_robot.planning.task import load_task

TASKS = Path(__file__).resolve().parents[2] / "tasks"
UNSHIPPED_TASKS = Path(__file__).resolve().parents[2] / "unshipped_tasks"


def test_highest_score_or_explicit_index():
    task = load_task("drawer", TASKS)
    parts = list(example("drawer").parts)
    assert choose_target(task, parts) == 0
    parts[2] = dataclasses.replace(parts[2], score=0.99)
    assert choose_target(task, parts) == 2
    assert choose_target(task, parts, index=0) == 0
    with pytest.raises(InputError) as info:
        choose_target(task, parts, index=1)
    assert "line_fixed_handle" in info.value.one_line() and "[0, 2]" in info.value.one_line()
    with pytest.raises(InputError):
        choose_target(task, parts, index=7)
    with pytest.raises(InputError) as info:
        choose_target(load_task("hinge_lid", TASKS), parts)
    assert "hinge_lid" in info.value.one_line() and "slider_drawer" in info.value.one_line()


def test_handle_on_the_front_is_used_else_the_top_edge():
    task = load_task("drawer", TASKS)
    parts = list(example("drawer").parts)
    assert find_handle(task, parts, 0) == 1
    poses = resolve_task_poses(task, parts, 0)
    handle = parts[1]
    np.testing.assert_allclose(poses.grasp[:3, 2], -parts[0].R[:, 2])  # toward the front
    # in front of the handle's centre, standing off the front by the face clearance
    drawer = parts[0]
    local = drawer.R.T @ (poses.grasp[:3, 3] - drawer.t)
    handle_local = drawer.R.T @ (handle.t - drawer.t)
    np.testing.assert_allclose(local[:2], handle_local[:2], atol=1e-12)
    front = local[2] - drawer.extents[2] / 2
    assert front == pytest.approx(
        max(task.handle.grasp.face_clearance_m, handle_local[2] - drawer.extents[2] / 2)
    )
    # a horizontal bar: fingers close across it, vertically
    assert abs(poses.grasp[:3, 0] @ handle.R[:, 0]) < 1e-9
    assert abs(abs(poses.grasp[:3, 0] @ parts[0].R[:, 1]) - 1.0) < 1e-9
    # the same handle 0.3 m to the side is not on this drawer
    moved = dataclasses.replace(handle, t=handle.t + 0.3 * parts[0].R[:, 0])
    assert find_handle(task, [parts[0], moved, parts[2]], 0) is None
    edge = resolve_task_poses(task, [parts[0], moved, parts[2]], 0)
    drawer = parts[0]
    local = drawer.R.T @ (edge.grasp[:3, 3] - drawer.t)
    np.testing.assert_allclose(local, [0.0, 0.07 - 0.015, 0.15 - 0.01], atol=1e-12)
    np.testing.assert_allclose(edge.grasp[:3, 2], -drawer.R[:, 1])  # down onto the edge


def test_vertical_bar_closes_horizontally():
    task = load_task("hinge_door", UNSHIPPED_TASKS)
    parts = list(example("hinge_door").parts)
    poses = resolve_task_poses(task, parts, 0)
    assert poses.handle_index == 1
    closing = poses.grasp[:3, 0]
    assert abs(closing[2]) < 1e-9  # the bar is vertical
    R = poses.grasp[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_pre_grasp_retreat_and_flip():
    task = load_task("hinge_lid", TASKS)
    parts = list(example("hinge_lid").parts)
    poses = resolve_task_poses(task, parts, 0)
    np.testing.assert_allclose(
        poses.grasp[:3, 3] - poses.pre_grasp[:3, 3], task.pre_grasp_m * poses.grasp[:3, 2]
    )
    release = poses.motion.poses[-1]
    np.testing.assert_allclose(
        release[:3, 3] - poses.retreat[:3, 3], task.retreat_m * release[:3, 2]
    )
    flipped = resolve_task_poses(task, parts, 0, flip=True)
    np.testing.assert_allclose(flipped.grasp[:3, 2], poses.grasp[:3, 2])
    np.testing.assert_allclose(flipped.grasp[:3, 0], -poses.grasp[:3, 0])
    # opening lifts the free edge
    assert poses.motion.positions[-1, 2] > poses.motion.positions[0, 2] + 0.1


def test_up_rule_raises_the_handle_whichever_way_it_rests():
    task = load_task("hinge_handle", TASKS)
    (handle,) = example("hinge_handle").parts
    up = resolve_task_poses(task, [handle], 0)
    assert up.motion.positions[-1, 2] > up.motion.positions[0, 2]
    # the same handle resting tilted to the other side (same pivot axis): the other sense
    pivot = handle.t - handle.R[:, 2] * handle.extents[2] / 2
    tilt = np.radians(60.0)
    z = np.array([np.sin(tilt), 0.0, np.cos(tilt)])
    x = handle.R[:, 0]
    R = np.column_stack([x, np.cross(z, x), z])
    other = dataclasses.replace(handle, R=R, t=pivot + z * handle.extents[2] / 2)
    down_side = resolve_task_poses(task, [other], 0)
    assert down_side.motion.positions[-1, 2] > down_side.motion.positions[0, 2]
    assert np.sign(down_side.angle_rad) != np.sign(up.angle_rad)


def test_a_handle_folded_flat_is_grasped_standing_further_off():
    """hinge_handle: the apex of a standing handle is taken 1.5 cm outside it, that of one
    lying level (folded around its bucket) 2.5 cm (``level_offset_m``)."""
    task = load_task("hinge_handle", TASKS)
    (handle,) = example("hinge_handle").parts
    R = np.asarray(handle.R)
    assert abs(R[2, 2]) > np.sin(np.radians(task.grasp.level_within_deg))  # it stands

    def outside_apex(part) -> float:
        grasp = resolve_task_poses(task, [part], 0).grasp
        apex = np.asarray(part.t) + np.asarray(part.R)[:, 2] * part.extents[2] / 2
        return float((grasp[:3, 3] - apex) @ np.asarray(part.R)[:, 2])

    assert outside_apex(handle) == pytest.approx(task.grasp.offset_m[2])
    pivot = handle.t - R[:, 2] * handle.extents[2] / 2
    for lean_deg, level in ((75.0, True), (65.0, False)):
        lean = np.radians(lean_deg)
        z = np.cos(lean) * np.array([0.0, 0.0, 1.0]) + np.sin(lean) * np.cross(R[:, 0], [0, 0, 1])
        z /= np.linalg.norm(z)
        turned = dataclasses.replace(
            handle,
            R=np.column_stack([R[:, 0], np.cross(z, R[:, 0]), z]),
            t=pivot + z * handle.extents[2] / 2,
        )
        offset = task.grasp.level_offset_m if level else task.grasp.offset_m
        assert outside_apex(turned) == pytest.approx(offset[2])


def test_a_lid_is_pinched_under_its_top_face_whatever_its_estimated_thickness():
    task = load_task("hinge_lid", TASKS)
    lid = example("hinge_lid").parts[0]
    top = lid.t + lid.R[:, 2] * lid.extents[2] / 2.0
    grasps = []
    for thickness in (0.005, 0.02, 0.045):
        extents = np.array([lid.extents[0], lid.extents[1], thickness])
        thick = dataclasses.replace(lid, t=top - lid.R[:, 2] * thickness / 2.0, extents=extents)
        grasp = resolve_task_poses(task, [thick], 0).grasp
        local = thick.R.T @ (grasp[:3, 3] - top)
        # 1.2 cm in from the free edge, 3 mm under the top face
        np.testing.assert_allclose(local, [0.0, lid.extents[1] / 2.0 - 0.012, -0.003], atol=1e-12)
        grasps.append(grasp)
    np.testing.assert_allclose(grasps[0], grasps[2], atol=1e-12)


def test_a_lid_handle_on_its_top_or_front_edge_is_approached_from_that_face():
    """hinge_lid: a handle on the lid's top is approached from above, one on its free edge
    horizontally toward the hinge; a handle on the box's side is not the lid's."""
    from yoeo_robot.parts import CLASS_IDS

    task = load_task("hinge_lid", TASKS)
    lid = example("hinge_lid").parts[0]
    R, half = np.asarray(lid.R), np.asarray(lid.extents) / 2

    def handle(local_centre, x_axis):
        ex = np.asarray(x_axis, float)
        z = R[:, 2] if abs(ex @ R[:, 2]) < 0.9 else R[:, 1]
        Rh = np.column_stack([ex, np.cross(z, ex), z])
        return dataclasses.replace(
            lid,
            class_id=CLASS_IDS["line_fixed_handle"],
            score=0.9,
            t=np.asarray(lid.t) + R @ np.asarray(local_centre, float),
            R=Rh,
            extents=np.array([0.1, 0.02, 0.025]),
        )

    on_top = handle([0.0, half[1] - 0.05, half[2] + 0.0125], R[:, 0])
    poses = resolve_task_poses(task, [lid, on_top], 0)
    assert poses.handle_index == 1
    np.testing.assert_allclose(poses.grasp[:3, 2], -R[:, 2], atol=1e-9)  # straight down
    # standing off the top by the face clearance
    local = R.T @ (poses.grasp[:3, 3] - np.asarray(lid.t))
    assert local[2] - half[2] == pytest.approx(task.handle.grasp.face_clearance_m)
    on_edge = handle([0.0, half[1] + 0.0125, 0.0], R[:, 0])
    poses = resolve_task_poses(task, [lid, on_edge], 0)
    assert poses.handle_index == 1
    np.testing.assert_allclose(poses.grasp[:3, 2], -R[:, 1], atol=1e-9)  # toward the hinge
    # across the bar: the fingers close vertically
    assert abs(abs(poses.grasp[:3, 0] @ R[:, 2]) - 1.0) < 1e-9
    # a round knob there: its closing axis (front-to-back) runs along the approach, so the
    # fingers close along the hinge, beside the knob, none pressed under the lid's edge
    knob = dataclasses.replace(
        on_edge, class_id=CLASS_IDS["round_fixed_handle"], extents=np.array([0.025] * 3)
    )
    poses = resolve_task_poses(task, [lid, knob], 0)
    np.testing.assert_allclose(poses.grasp[:3, 2], -R[:, 1], atol=1e-9)
    assert abs(abs(poses.grasp[:3, 0] @ R[:, 0]) - 1.0) < 1e-9
    # whichever of the lid's axes lies a hair nearer the approach
    for lean in (0.02, -0.02):
        approach = -R[:, 1] + lean * R[:, 0]
        closing = _closing_along_face(lid, approach / np.linalg.norm(approach))
        assert abs(closing @ R[:, 0]) > 0.999 * np.linalg.norm(closing)
    on_side = handle([half[0] + 0.0125, 0.0, -0.03], R[:, 1])
    assert find_handle(task, [lid, on_side], 0) is None
    # without a handle the free edge is pinched, as before
    assert resolve_task_poses(task, [lid], 0).handle_index is None
