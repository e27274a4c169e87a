"""The physical world: the MJCF from the robot model, and scripted grasps on hand-built objects.

The objects (:mod:`yoeo_robot.sim.physics.examples`: a cabinet with one drawer and a round
knob, a box with a hinged lid and a knob) are placed in
front of the arm with their fronts toward it, and handled by the arm alone: the grasp, the
pull and the lift move the object only through the fingers' contacts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoeo_robot.geometry import make_T, rotation_about
from yoeo_robot.planning.ik import solve_ik
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.sim.physics import scripted
from yoeo_robot.sim.physics.config import PhysicsConfig
from yoeo_robot.sim.physics.examples import KNOB_RIM_M
from yoeo_robot.sim.physics.examples import cabinet_with_drawer as _cabinet_with_drawer
from yoeo_robot.sim.physics.examples import lidded_box as _lidded_box
from yoeo_robot.sim.physics.mjcf import build_mjcf, convex_pieces
from yoeo_robot.sim.physics.world import PhysicsWorld
from yoeo_robot.sim.world import PlacedObject, TableSpec
from yoeo_robot.synth.shapes import (
    arc_tube,
    disc_cross_section,
)

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def _place(obj, x_m: float, y_m: float = -0.25, yaw_jitter_rad: float = 0.0) -> PlacedObject:
    """The object's front (-y) toward the arm (-x of the base)."""
    R = rotation_about(Z, -math.pi / 2 + yaw_jitter_rad)
    return PlacedObject(obj, make_T(R, np.array([x_m, y_m, 0.0])), -R[:, 1], 0)


def _knob_grasp(placed: PlacedObject, knob_part: int, offset_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``base_T_tool`` on the knob's cap: approach into the front, fingers closing up-down."""
    T = placed.base_T_part(knob_part)
    cap_centre = T[:3, :3] @ np.array(
        [0.0, 0.0, placed.obj.parts[knob_part].extents[2] / 2 - 0.005]
    )
    approach = -placed.facing_base
    R = np.column_stack([Z, np.cross(approach, Z), approach])
    return make_T(R, cap_centre + T[:3, 3] + np.asarray(offset_m))


@pytest.fixture(scope="module")
def robot():
    return load_robot("j2n6s300")


def _world_at_pregrasp(robot, placed, grasp, *, locked=()):
    pre = grasp.copy()
    pre[:3, 3] -= 0.10 * grasp[:3, 2]
    q = solve_ik(robot, pre, robot.home_q).q
    return PhysicsWorld.build(placed=placed, table=TableSpec(), arm_q=q, locked_parts=locked)


def _grasp_and_pull(robot, placed, grasp, *, pull_m=0.25, locked=()):
    """Approach, close the hand, pull straight out along the drawer's axis; returns the
    world and the largest |torque| / limit per joint seen while pulling."""
    world = _world_at_pregrasp(robot, placed, grasp, locked=locked)
    scripted.move_tool(world, grasp, speed_mps=0.08)
    world.close_fingers()
    world.step(1.0)
    peak = np.zeros(6)

    def watch(w):
        nonlocal peak
        peak = np.maximum(peak, np.abs(w.arm_torque) / w.torque_limit)

    pull = scripted.translate(world.tool_pose(), placed.facing_base * pull_m, 5.0)
    scripted.follow_path(world, pull, 5.5, on_tick=watch)
    return world, peak


# ---------------------------------------------------------------------------- the model


@pytest.mark.parametrize("name", ["j2n6s300", "j2s6s300", "j2s6s200"])
def test_mjcf_forward_kinematics_match_pinocchio(name):
    import mujoco

    robot = load_robot(name)
    mjcf = build_mjcf(name)
    model = mujoco.MjModel.from_xml_string(mjcf.xml)
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    adr = [model.jnt_qposadr[model.joint(j).id] for j in mjcf.layout.arm_joints]
    lo = np.where(np.isfinite(robot.lower), robot.lower, -2 * np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, 2 * np.pi)
    rng = np.random.default_rng(3)
    worst_m = worst_rot = 0.0
    for q in rng.uniform(lo, hi, size=(25, 6)):
        data.qpos[adr] = q
        mujoco.mj_kinematics(model, data)
        T = robot.fk(q)
        worst_m = max(worst_m, float(np.linalg.norm(data.site_xpos[site] - T[:3, 3])))
        R = data.site_xmat[site].reshape(3, 3)
        worst_rot = max(
            worst_rot, float(np.arccos(np.clip((np.trace(R.T @ T[:3, :3]) - 1) / 2, -1, 1)))
        )
    assert worst_m < 1e-4
    assert worst_rot < 1e-6
    # joint limits and speed limits are the URDF's
    for i, joint in enumerate(mjcf.layout.arm_joints):
        jid = model.joint(joint).id
        assert bool(model.jnt_limited[jid]) == np.isfinite(robot.lower[i])
        if model.jnt_limited[jid]:
            np.testing.assert_allclose(model.jnt_range[jid], [robot.lower[i], robot.upper[i]])
    assert len(mjcf.layout.finger_joints) == robot.spec.fingers


def test_actuators_are_torque_limited_velocity_servos():
    world = PhysicsWorld.build()
    np.testing.assert_allclose(world.torque_limit, [30.5, 30.5, 30.5, 6.8, 6.8, 6.8])
    np.testing.assert_allclose(world.velocity_limit, np.radians([36, 36, 36, 48, 48, 48]))
    commanded = world.set_arm_velocity(np.full(6, 10.0))
    np.testing.assert_allclose(commanded, world.velocity_limit)
    # a commanded joint velocity is tracked (gravity is compensated inside the limits)
    q0 = world.arm_q
    qdot = np.radians([10.0, -8.0, 6.0, 15.0, -12.0, 20.0])
    world.set_arm_velocity(qdot)
    world.step(1.0)
    np.testing.assert_allclose(world.arm_qdot, qdot, atol=np.radians(0.5))
    np.testing.assert_allclose(world.arm_q - q0, qdot * 1.0, atol=np.radians(1.0))
    world.set_arm_velocity(np.zeros(6))
    world.step(0.5)
    assert np.all(np.abs(world.arm_qdot) < np.radians(0.2))
    assert np.all(np.abs(world.arm_torque) <= world.torque_limit + 1e-9)


def test_object_parts_keep_their_joints_masses_and_hollow_drawer():
    obj = _cabinet_with_drawer()
    obj.set_joint_state(0, 0.05)
    placed = _place(obj, 0.8)
    world = PhysicsWorld.build(placed=placed, table=TableSpec())
    model = world.model
    # the drawer starts where the object was, and its pose is the object's own
    assert world.object_joint(0) == pytest.approx(0.05)
    np.testing.assert_allclose(world.part_poses()[0], placed.base_T_part(0), atol=1e-9)
    np.testing.assert_allclose(world.part_poses()[1], placed.base_T_part(1), atol=1e-9)
    jid = model.joint("part_0_joint").id
    assert model.jnt_type[jid] == 2  # slide
    np.testing.assert_allclose(model.jnt_range[jid], [0.0, 0.3])
    assert model.dof_damping[model.jnt_dofadr[jid]] > 0
    assert model.dof_frictionloss[model.jnt_dofadr[jid]] > 0
    # mass from volume: five MDF boxes (front and an open tray)
    pieces = convex_pieces(obj.parts[0].mesh)
    assert [p.kind for p in pieces] == ["box"] * 5
    volume = sum(p.volume_m3 for p in pieces)
    drawer_body = model.body("part_0").id
    assert model.body_mass[drawer_body] == pytest.approx(650.0 * volume, rel=1e-6)
    # the tray's cavity is empty: its centre lies inside none of the pieces
    cavity = np.zeros(3)  # the part frame's origin: the box centre, mid-tray
    for piece in pieces:
        inside = np.all(np.abs(cavity - piece.centre) < piece.half_extents)
        assert not inside


def test_concave_piece_is_split_and_its_gap_kept():
    handle = arc_tube(0.06, 0.04, disc_cross_section(0.006))
    pieces = convex_pieces(handle)
    assert len(pieces) > 1
    total = sum(p.volume_m3 for p in pieces)
    assert total < 1.5 * handle.volume  # a filled hull would be about 10x
    from scipy.spatial import Delaunay

    gap = np.array([0.0, 0.0, 0.02])  # under the bow, where fingers go
    for piece in pieces:
        vertices = piece.vertices if piece.kind == "mesh" else None
        if vertices is not None:
            assert Delaunay(vertices).find_simplex(gap) < 0


# ---------------------------------------------------------------------------- behaviour


def test_drawer_opens_under_a_grasp_and_pull(robot):
    placed = _place(_cabinet_with_drawer(), 0.8)
    grasp = _knob_grasp(placed, 1)
    world, peak = _grasp_and_pull(robot, placed, grasp)
    assert world.object_joint(0) >= 0.18
    # a free drawer takes well under the arm's torque limits (see the locked one below)
    assert peak.max() < 0.8


def test_drawer_stays_shut_when_the_grasp_is_3cm_off_the_knob(robot):
    placed = _place(_cabinet_with_drawer(), 0.8)
    # the grasp centre 3 cm beside the knob's rim (along the front, across the fingers)
    grasp = _knob_grasp(placed, 1, offset_m=(0.0, KNOB_RIM_M + 0.03, 0.0))
    world, _ = _grasp_and_pull(robot, placed, grasp)
    assert world.object_joint(0) < 0.02


def test_lid_rises_under_a_scripted_lift(robot):
    placed = _place(_lidded_box(), 0.72)
    grasp = _knob_grasp(placed, 1)
    world = _world_at_pregrasp(robot, placed, grasp)
    scripted.move_tool(world, grasp, speed_mps=0.08)
    world.close_fingers()
    world.step(1.0)
    point, axis = placed.joint_axis_base(0)
    lift = scripted.rotate_about_axis(world.tool_pose(), point, axis, math.radians(40.0), 4.0)
    scripted.follow_path(world, lift, 4.5)
    assert math.degrees(world.object_joint(0)) >= 20.0


def test_locked_drawer_drives_the_arm_to_its_torque_limit(robot):
    placed = _place(_cabinet_with_drawer(), 0.8)
    grasp = _knob_grasp(placed, 1)
    world, peak = _grasp_and_pull(robot, placed, grasp, locked=[0])
    assert abs(world.object_joint(0)) < 1e-3
    assert peak.max() >= 0.999
    assert np.all(np.abs(world.arm_torque) <= world.torque_limit + 1e-9)


def _seeded_pull(robot, seed: int):
    rng = np.random.default_rng(seed)
    placed = _place(
        _cabinet_with_drawer(),
        0.8,
        y_m=-0.25 + rng.uniform(-0.02, 0.02),
        yaw_jitter_rad=math.radians(rng.uniform(-3.0, 3.0)),
    )
    world, _ = _grasp_and_pull(robot, placed, _knob_grasp(placed, 1), pull_m=0.1)
    return world.state(), world.object_joint(0)


def test_same_seed_same_outcome(robot):
    state_a, opening_a = _seeded_pull(robot, 11)
    state_b, opening_b = _seeded_pull(robot, 11)
    np.testing.assert_array_equal(state_a, state_b)
    assert opening_a == opening_b
    state_c, _ = _seeded_pull(robot, 12)
    assert not np.array_equal(state_a[: len(state_c)], state_c[: len(state_a)])


def test_config_validates_its_ranges():
    from yoeo_robot.sim.physics.config import ArmPhysics, SolverSettings

    with pytest.raises(ValueError, match="torque_limit_nm"):
        ArmPhysics(torque_limit_nm=(1.0, 2.0))
    with pytest.raises(ValueError, match="whole multiple"):
        SolverSettings(timestep_s=0.003, control_period_s=0.01)
    with pytest.raises(ValueError, match="locked parts"):
        build_mjcf(placed=_place(_cabinet_with_drawer(), 0.8), locked_parts=[7])
    assert PhysicsConfig().solver.integrator == "implicitfast"


@pytest.mark.parametrize("category", ["cabinet", "bucket", "microwave"])
def test_procedural_objects_build_and_rest(category):
    from yoeo_robot.sim.world import default_world, place_object

    world = default_world(0)
    rng = np.random.default_rng(1)
    placed = place_object(world, category, rng)
    physics = PhysicsWorld.build(placed=placed, table=world.table)
    start = physics.object_joints()
    physics.step(0.5)
    # nothing pushes the object: every part stays where it stood (within its stops' give)
    np.testing.assert_allclose(physics.object_joints(), start, atol=3e-3)
    for k, pose in enumerate(physics.part_poses()):
        np.testing.assert_allclose(pose[:3, 3], placed.base_T_part(k)[:3, 3], atol=3e-3)


@pytest.mark.slow
def test_every_procedural_category_builds_and_rests():
    from yoeo_robot.synth.objects import CATEGORIES

    for category in CATEGORIES:
        test_procedural_objects_build_and_rest(category)


def test_settling_lets_gravity_close_a_lid_left_ajar_and_tells_the_scene():
    """Before the camera's view the world runs with the arm holding: a lid left ajar falls
    shut, and the scene's object takes the state the lid came to rest at."""
    from types import SimpleNamespace

    from yoeo_robot.run.physical import settle

    placed = _place(_lidded_box(), 0.72)
    placed.obj.set_joint_state(0, 0.5)
    world = PhysicsWorld.build(placed=placed, table=TableSpec())
    scene = SimpleNamespace(placed=placed, states=np.asarray(placed.obj.joint_states, float))
    moved = settle(world, scene, duration_s=1.5)
    assert moved[0] < -0.3  # it fell most of the way
    assert world.object_joint(0) < 0.2
    # (clipped to its limits: resting on the box the lid reads a hair below 0)
    assert placed.obj.joint_states[0] == pytest.approx(world.object_joint(0), abs=2e-3)
    np.testing.assert_allclose(scene.states, placed.obj.joint_states)
    # a part resting where it is stays
    again = settle(world, scene, duration_s=0.5)
    assert abs(again[0]) < 0.02


def test_settling_runs_on_while_a_part_still_moves_and_stops_at_its_bound():
    """A part still moving after the first second (a bucket handle slipping off its rim) is
    waited for, up to a bound; one at rest ends the wait at the next check."""
    from types import SimpleNamespace

    from yoeo_robot.run.settle import SETTLE_MAX_S, SETTLE_S, settle

    class Decaying:
        def __init__(self, motion):
            self.t, self.motion = 0.0, motion

        def hold_arm(self):
            pass

        def step(self, duration_s):
            self.t += duration_s

        def object_joints(self):
            return np.array([self.motion(self.t)])

    def run(motion):
        obj = SimpleNamespace(joint_states=[0.0])
        obj.set_joint_state = lambda k, value, clip: obj.joint_states.__setitem__(k, value)
        scene = SimpleNamespace(placed=SimpleNamespace(obj=obj), states=np.zeros(1))
        world = Decaying(motion)
        settle(world, scene)
        return world.t, scene.states[0]

    def slow_fall(t):
        return 1.5 * (1.0 - np.exp(-t / 0.6))

    elapsed, state = run(slow_fall)
    assert SETTLE_S < elapsed < SETTLE_MAX_S and state == pytest.approx(1.5, abs=3e-3)
    elapsed, _ = run(lambda t: 0.1 * t)  # never at rest: the wait is bounded
    assert elapsed == pytest.approx(SETTLE_MAX_S)
    elapsed, _ = run(lambda t: 0.3)  # at rest from the start
    assert elapsed == pytest.approx(SETTLE_S + 0.25)
