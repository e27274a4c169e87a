"""The simulated source: deterministic scenes, solvable by construction, rendered views."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.capture.sim import (
    body_box,
    in_view,
    make_sim_scene,
    render_sim_capture,
    true_parts,
)
from yoeo_robot.errors import RuntimeFailure
from yoeo_robot.geometry import invert, transform_points
from yoeo_robot.parts import CLASS_IDS
from yoeo_robot.sim.world import default_world

DRAWER = CLASS_IDS["slider_drawer"]
HANDLE = CLASS_IDS["hinge_handle"]


@pytest.fixture(scope="module")
def world():
    return default_world(0)


def test_same_seed_same_scene(world):
    a = make_sim_scene(3, DRAWER, world=world, required_travel=0.2)[1]
    b = make_sim_scene(3, DRAWER, world=world, required_travel=0.2)[1]
    assert a.category == b.category and a.target_part == b.target_part
    assert np.allclose(a.base_T_object, b.base_T_object)
    assert a.obj.parts[a.target_part].class_id == DRAWER


def test_every_drawer_can_travel_as_far_as_the_task_pulls(world):
    for seed in range(4):
        _, placed, states = make_sim_scene(seed, DRAWER, world=world, required_travel=0.2)
        for k, part in enumerate(placed.obj.parts):
            if part.class_id == DRAWER:
                assert part.joint.upper - states[k] >= 0.2


def test_handles_start_folded_to_one_side(world):
    _, placed, states = make_sim_scene(1, HANDLE, world=world)
    k = placed.target_part
    limit = placed.obj.parts[k].joint.upper
    assert 0.39 * limit <= abs(states[k]) <= 0.76 * limit


def test_accept_callback_rejects_until_it_agrees(world):
    seen = []

    def accept(placed):
        seen.append(placed.category)
        return None if len(seen) >= 3 else "not this one"

    make_sim_scene(0, DRAWER, world=world, accept=accept)
    assert len(seen) == 3
    with pytest.raises(RuntimeFailure, match=r"no usable slider_drawer scene.*never"):
        make_sim_scene(0, DRAWER, world=world, accept=lambda placed: "never")


def test_keep_refusals_do_not_use_up_the_objects(world):
    from yoeo_robot.capture import sim

    kept, accepted = [], []

    def keep(placed):
        kept.append(placed.category)
        return None if len(kept) % 4 == 0 else "no handle"

    def accept(placed):
        accepted.append(placed.category)
        return "never"

    with pytest.raises(RuntimeFailure, match=rf"in {sim._MAX_OBJECTS} objects \((\d+) drawn"):
        make_sim_scene(0, DRAWER, world=world, keep=keep, accept=accept)
    # the objects the cheap test refused did not count: all went on to be placed (a few of
    # them found no placement) and to the full test, with three refusals before each
    assert 0.8 * sim._MAX_OBJECTS <= len(accepted) <= sim._MAX_OBJECTS
    assert len(kept) >= 4 * len(accepted)


def test_a_lid_task_that_needs_a_handle_gets_a_lid_with_one():
    from yoeo_robot.planning.policy import find_handle
    from yoeo_robot.planning.task import load_task

    task = load_task("hinge_lid")
    assert task.handle is not None and task.handle.required_in_sim
    lid = CLASS_IDS["hinge_lid"]
    world = default_world(0)
    for seed in range(3):
        _, placed, _ = make_sim_scene(
            seed,
            lid,
            world=world,
            keep=lambda p: (
                None if find_handle(task, true_parts(p), p.target_part) is not None else "no handle"
            ),
        )
        handle = find_handle(task, true_parts(placed), placed.target_part)
        assert handle is not None and placed.obj.parts[handle].parent == placed.target_part


def test_true_parts_and_body_box_are_in_the_base_frame(world):
    _, placed, _ = make_sim_scene(2, DRAWER, world=world)
    parts = true_parts(placed)
    k = placed.target_part
    assert parts[k].frame == "base" and parts[k].joint_type == 2
    assert np.allclose(parts[k].pose, placed.base_T_part(k))
    box = body_box(placed)
    body_base = transform_points(placed.base_T_object, placed.obj.body.vertices)
    assert box.contains(body_base, margin_m=1e-6).all()
    centre = transform_points(invert(box.base_T_box), body_base.mean(axis=0)[None])[0]
    assert np.all(np.abs(centre) <= box.extents / 2)
    assert in_view(world, placed, k)


def test_rendered_capture_is_the_true_camera_view(world):
    w, placed, states = make_sim_scene(0, DRAWER, world=world, required_travel=0.2)
    capture = render_sim_capture(w, placed, states, 0, DRAWER, n_points=6000)
    assert capture.num_points == 6000 and capture.source == "sim:0"
    assert capture.camera_id == world.camera_serial
    assert capture.truth.placed is placed and capture.scene.num_points == 6000
    assert capture.pixel_index is not None and capture.veil.shape == (6000,)
    # object points lie on the object's true box in the base frame
    base = transform_points(world.base_T_camera, capture.points[capture.scene.object_mask])
    lo, hi = placed.bounds_base()
    assert np.all(base >= lo - 0.03) and np.all(base <= hi + 0.03)
