"""The tripod camera's view of the physical scene: the arm is drawn, hides what it hides, and
carries no part label; with the arm clear of the object the view is the plain object view."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.parts import JointType
from yoeo_robot.planning.ik import solve_ik
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.sim.physics.render import (
    arm_meshes,
    arm_pixel_mask,
    at_state,
    placed_at_state,
    render_physical_view,
)
from yoeo_robot.sim.physics.world import PhysicsWorld
from yoeo_robot.sim.world import default_world, place_object, render_object_view


@pytest.fixture(scope="module")
def scene():
    world = default_world(0)
    placed = place_object(world, "cabinet", np.random.default_rng(1))
    physics = PhysicsWorld.build(placed=placed, table=world.table)
    robot = load_robot(world.robot)
    # the tool 25 cm from the object's centre toward the camera: the arm stands in between
    centre = placed.bounds_base().mean(axis=0)
    toward = world.camera_position - centre
    goal = robot.fk(robot.home_q)
    goal[:3, 3] = centre + 0.25 * toward / np.linalg.norm(toward)
    q_front = solve_ik(robot, goal, robot.home_q).q
    return world, placed, physics, robot.home_q, q_front


def _every(world) -> int:
    return world.depth_intrinsics.width * world.depth_intrinsics.height


def _grown(mask: np.ndarray) -> np.ndarray:
    """``mask`` and its 4-neighbours (whose flying-pixel draws see the mask's edge)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def test_arm_meshes_follow_the_geoms(scene):
    _, _, physics, home, _ = scene
    physics.reset_arm(home)
    meshes = arm_meshes(physics)
    # six link cylinders, the base's, and two capsules per finger
    assert len(meshes) == 7 + 2 * len(physics.layout.finger_joints)
    assert all(m.is_watertight for m in meshes)
    # the tool point lies between the fingers' meshes, near the hand's
    tool = physics.tool_pose()[:3, 3]
    nearest = min(float(np.min(np.linalg.norm(m.vertices - tool, axis=1))) for m in meshes)
    assert nearest < 0.12


def test_placed_at_state_follows_the_physical_joints(scene):
    _, placed, physics, _, _ = scene
    k = next(i for i, p in enumerate(placed.obj.parts) if p.joint.joint_type != JointType.fixed)
    qpos = physics.data.qpos.copy()
    qadr = physics.model.jnt_qposadr[physics.model.joint(physics.layout.object_joints[k]).id]
    travel = 0.5 * placed.obj.parts[k].joint.upper
    qpos[qadr] = travel
    with at_state(physics, qpos, physics.data.qvel, physics.data.act):
        moved = placed_at_state(placed, physics)
        poses = physics.part_poses()
    assert moved.obj.joint_states[k] == pytest.approx(travel)
    assert placed.obj.joint_states[k] == 0.0  # the original is untouched
    for j, pose in enumerate(poses):
        np.testing.assert_allclose(pose, moved.base_T_part(j), atol=1e-9)
    # the context put the world back
    assert physics.data.qpos[qadr] == pytest.approx(placed.obj.joint_states[k])


def test_the_arm_hides_the_object_and_carries_no_label(scene):
    world, placed, physics, home, front = scene
    n = _every(world)
    physics.reset_arm(home)
    away, frame_away = render_physical_view(world, physics, placed, np.random.default_rng(5))
    physics.reset_arm(front)
    near, frame_near = render_physical_view(world, physics, placed, np.random.default_rng(5), n)
    _, frame_plain = render_object_view(
        world, placed_at_state(placed, physics), np.random.default_rng(5), n
    )
    mask = arm_pixel_mask(frame_near, arm_meshes(physics))
    # the arm's pixels are exactly those it brings nearer than the plain view's surface
    depth, plain_depth = frame_near.depth_clean_m, frame_plain.depth_clean_m
    nearer = (depth > 0) & ((plain_depth == 0) | (depth < plain_depth - 1e-6))
    np.testing.assert_array_equal(mask, nearer)
    assert mask.sum() > 2000
    # no part label on them, not the object either
    assert np.all(frame_near.instance[mask] == -1)
    assert np.all(frame_near.semantic[mask] == 0)
    assert not frame_near.object_mask[mask].any()
    # the object's points the arm stands in front of are gone from the view and the cloud
    hidden = frame_away.object_mask & ~frame_near.object_mask
    assert hidden.sum() > 1000
    assert not (hidden & ~_grown(mask)).any()
    assert near.object_mask.sum() < away.object_mask.sum() - 1000
    assert near.meta["arm_q_rad"] == pytest.approx(list(front), abs=1e-6)


def test_with_the_arm_clear_the_view_is_the_object_view(scene):
    world, placed, physics, home, _ = scene
    n = _every(world)
    physics.reset_arm(home)
    view, frame = render_physical_view(world, physics, placed, np.random.default_rng(7), n)
    plain, frame_plain = render_object_view(
        world, placed_at_state(placed, physics), np.random.default_rng(7), n
    )
    mask = arm_pixel_mask(frame, arm_meshes(physics))
    assert mask.sum() > 2000  # the arm's base is in the tripod's view
    assert not (mask & frame_plain.object_mask).any()  # ... but clear of the object
    off = ~_grown(mask)
    for name in ("depth_m", "depth_clean_m", "semantic", "instance", "npcs", "color", "flying"):
        np.testing.assert_allclose(
            getattr(frame, name)[off], getattr(frame_plain, name)[off], atol=1e-9, err_msg=name
        )
    np.testing.assert_array_equal(frame.object_mask, frame_plain.object_mask)
    # the object's points, their labels and NPCS are the plain view's
    for name in ("points", "semantic", "instance", "npcs"):
        np.testing.assert_allclose(
            getattr(view, name)[view.object_mask],
            getattr(plain, name)[plain.object_mask],
            atol=1e-9,
            err_msg=name,
        )
    np.testing.assert_allclose(view.part_t, plain.part_t, atol=1e-9)


def test_the_arm_mask_with_a_labs_camera_errors():
    from yoeo_robot.sim.lab import LabErrorSpec

    world = default_world(3, lab=LabErrorSpec())
    assert world.true_depth_intrinsics != world.depth_intrinsics
    placed = place_object(world, "cabinet", np.random.default_rng(1))
    physics = PhysicsWorld.build(placed=placed, table=world.table)
    n = _every(world)
    _, frame = render_physical_view(world, physics, placed, np.random.default_rng(2), n)
    state = placed_at_state(placed, physics)
    _, plain = render_object_view(world, state, np.random.default_rng(2), n)
    assert frame.intrinsics == world.depth_intrinsics  # the nominal camera is reported
    mask = arm_pixel_mask(frame, arm_meshes(physics), intrinsics=world.true_depth_intrinsics)
    depth, plain_depth = frame.depth_clean_m, plain.depth_clean_m
    nearer = (depth > 0) & ((plain_depth == 0) | (depth < plain_depth - 1e-6))
    assert mask.sum() > 2000
    np.testing.assert_array_equal(mask, nearer)
