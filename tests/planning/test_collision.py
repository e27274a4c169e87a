"""Collision checks: the table, the object box, the contact exemption."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from yoeo_robot.errors import SafetyRefusal
from yoeo_robot.planning.collision import (
    CollisionConfig,
    ObjectBox,
    Table,
    check_trajectory,
    link_displacement_bounds,
    object_box_from_parts,
)
from yoeo_robot.planning.errors import CollisionRefusal
from yoeo_robot.planning.examples import example
from yoeo_robot.planning.planner import plan_task
from yoeo_robot.planning.task import load_task
from yoeo_robot.planning.timing import PHASES, joint_line, parametrize


def test_move_through_the_table_is_refused_naming_the_link(robot):
    # lower the arm from Home by opening the shoulder until the hand is below the table
    q_low = robot.home_q + np.radians([0.0, 100.0, 40.0, 0.0, 0.0, 0.0])
    assert robot.fk(q_low)[2, 3] < -0.05
    traj = parametrize(robot, joint_line(robot.home_q, q_low)).trajectory
    with pytest.raises(CollisionRefusal) as info:
        check_trajectory(robot, traj, table=Table(0.0), time_offset_s=5.0)
    err = info.value
    assert isinstance(err, SafetyRefusal) and err.exit_code == 4
    assert err.obstacle == "table"
    assert err.link in {"fingers", "link_6", "link_5", "link_4"}
    assert err.link in err.one_line() and "table" in err.one_line()
    assert 5.0 < err.time_s < 5.0 + traj.duration_s
    assert f"t = {err.time_s:.2f} s" in err.one_line()
    # the same move above a lower table is fine
    report = check_trajectory(robot, traj, table=Table(-1.0))
    assert report.min_table_clearance_m > 0.2
    assert report.samples_checked == len(traj)


def _reach_segment(robot):
    scene = example("drawer")
    plan = plan_task(
        load_task("drawer"), list(scene.parts), robot, robot.home_q, object_box=scene.object_box
    )
    (reach,) = [s for s in plan.segments if s.name == "reach"]
    return reach.trajectory, plan


def test_fingers_may_enter_the_object_box_only_in_contact(robot):
    traj, plan = _reach_segment(robot)
    # a box around the handle's grasp point: the fingers end inside it
    T = np.eye(4)
    T[:3, 3] = plan.grasp_pose[:3, 3]
    box = ObjectBox(T, np.array([0.04, 0.04, 0.04]))
    assert box.contains(plan.grasp_pose[:3, 3][None])[0]
    report = check_trajectory(robot, traj, object_box=box)
    assert report.min_object_clearance_m > 0.0
    as_approach = dataclasses.replace(traj, phase=np.zeros(len(traj), dtype=np.int16))
    with pytest.raises(CollisionRefusal) as info:
        check_trajectory(robot, as_approach, object_box=box)
    assert info.value.link == "fingers"
    assert info.value.obstacle == "object box"
    assert "approach phase" in info.value.one_line()
    # exempting nothing refuses the contact phase too
    strict = CollisionConfig(contact_exempt_links=())
    with pytest.raises(CollisionRefusal):
        check_trajectory(robot, traj, object_box=box, config=strict)


def test_arm_link_inside_the_box_is_refused_even_in_contact(robot):
    traj, _ = _reach_segment(robot)
    wrist = robot.link_poses(traj.q[len(traj) // 2])["link_4"][:3, 3]
    T = np.eye(4)
    T[:3, 3] = wrist
    box = ObjectBox(T, np.array([0.05, 0.05, 0.05]))
    with pytest.raises(CollisionRefusal) as info:
        check_trajectory(robot, traj, object_box=box)
    assert info.value.link != "fingers"
    assert PHASES[traj.phase[0]] == "contact"


def test_object_box_from_parts_encloses_every_corner():
    scene = example("drawer")
    parts = list(scene.parts)
    box = object_box_from_parts(parts, parts[0])
    np.testing.assert_allclose(box.base_T_box[:3, :3], parts[0].R)
    for part in parts:
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
        corners = (signs * part.extents) @ part.R.T + part.t
        assert np.all(box.contains(corners, margin_m=1e-9))
    roundtrip = ObjectBox.from_dict(box.to_dict())
    np.testing.assert_allclose(roundtrip.base_T_box, box.base_T_box)
    np.testing.assert_allclose(roundtrip.extents, box.extents)


def _cylinder_points(go, count: int, rng) -> np.ndarray:
    """Points on the surface rims and mantle of a collision cylinder, in its own frame."""
    shape = go.geometry
    angle = rng.uniform(0.0, 2.0 * np.pi, count)
    z = rng.uniform(-shape.halfLength, shape.halfLength, count)
    z[: count // 4] = shape.halfLength
    z[count // 4 : count // 2] = -shape.halfLength
    return np.column_stack([shape.radius * np.cos(angle), shape.radius * np.sin(angle), z])


@pytest.mark.parametrize("name", ["j2n6s300", "j2s6s300"])
def test_link_displacement_bound_covers_every_point_of_every_link(name):
    from yoeo_robot.planning.robot import load_robot

    robot = load_robot(name)
    arms = link_displacement_bounds(robot)
    geoms = robot.collision_model.geometryObjects
    assert arms.shape == (robot.n_joints, len(geoms))
    rng = np.random.default_rng(3)
    lo = np.where(robot.continuous, -np.pi, robot.lower)
    hi = np.where(robot.continuous, np.pi, robot.upper)
    local = [_cylinder_points(go, 40, rng) for go in geoms]
    tightest = 0.0
    for _ in range(60):
        q0 = rng.uniform(lo, hi)
        # small and large moves, some of a single joint
        dq = rng.normal(0.0, rng.choice([0.01, 0.3, 1.5]), robot.n_joints)
        if rng.random() < 0.3:
            dq[np.arange(robot.n_joints) != rng.integers(robot.n_joints)] = 0.0
        q1 = robot.clamp(q0 + dq)
        bound = np.abs(q1 - q0) @ arms
        before = robot.collision_placements(q0)
        after = robot.collision_placements(q1)
        for g in range(len(geoms)):
            p0 = local[g] @ before[g][:3, :3].T + before[g][:3, 3]
            p1 = local[g] @ after[g][:3, :3].T + after[g][:3, 3]
            moved = float(np.max(np.linalg.norm(p1 - p0, axis=1)))
            assert moved <= bound[g] + 1e-12, (geoms[g].name, moved, bound[g])
            if bound[g] > 1e-6:
                tightest = max(tightest, moved / bound[g])
    # the bound is conservative, not vacuous: some moves come close to it
    assert tightest > 0.5


def test_coarse_check_with_bounds_finds_what_querying_every_sample_finds(robot):
    every = CollisionConfig(coarse_stride=1)
    coarse = CollisionConfig(coarse_stride=10)
    # the first sample through the table, wherever it falls between queried samples
    for bend_deg in (100.0, 95.0, 90.0, 85.0):
        q_low = robot.home_q + np.radians([0.0, bend_deg, 40.0, 0.0, 0.0, 0.0])
        traj = parametrize(robot, joint_line(robot.home_q, q_low)).trajectory
        errors = []
        for config in (every, coarse):
            with pytest.raises(CollisionRefusal) as info:
                check_trajectory(robot, traj, table=Table(0.0), config=config)
            errors.append(info.value)
        assert errors[0].link == errors[1].link
        assert errors[0].time_s == errors[1].time_s
        assert errors[0].one_line() == errors[1].one_line()
    # a safe plan: every sample cleared, with far fewer queries and the same minima
    scene = example("drawer")
    plan = plan_task(
        load_task("drawer"), list(scene.parts), robot, robot.home_q, object_box=scene.object_box
    )
    for seg in plan.segments:
        if seg.trajectory is None:
            continue
        full = check_trajectory(robot, seg.trajectory, object_box=scene.object_box, config=every)
        fast = check_trajectory(robot, seg.trajectory, object_box=scene.object_box, config=coarse)
        assert fast.samples_checked == full.samples_checked == len(seg.trajectory)
        assert full.distance_queries == len(seg.trajectory)
        assert fast.distance_queries < full.distance_queries / 2
        assert fast.min_table_link == full.min_table_link
        assert fast.min_object_link == full.min_object_link
        assert fast.min_table_clearance_m == pytest.approx(full.min_table_clearance_m, abs=1e-6)
        assert fast.min_object_clearance_m == pytest.approx(full.min_object_clearance_m, abs=1e-6)


def test_clearance_at_names_the_closest_link_and_goes_negative_inside():
    from yoeo_robot.planning.collision import clearance_at
    from yoeo_robot.planning.robot import load_robot

    robot = load_robot("j2n6s300")
    q = robot.home_q
    tool = robot.fk(q)
    around = np.eye(4)
    around[:3, 3] = tool[:3, 3]
    inside, link = clearance_at(robot, q, ObjectBox(around, np.full(3, 0.04)))
    assert inside < 0.0 and link in ("fingers", "link_6", "link_5")
    far = around.copy()
    far[:3, 3] = tool[:3, 3] + np.array([0.0, 0.0, 1.5])
    gap, _ = clearance_at(robot, q, ObjectBox(far, np.full(3, 0.04)))
    assert gap > 0.5


@pytest.mark.parametrize("name", ["j2n6s300", "j2s6s300", "j2s6s200"])
def test_the_geometry_past_joint_6_is_round_about_its_axis(name):
    # the planner does not re-check a flipped grasp whose joints 1-5 move as a refused one's:
    # that holds only while every collision shape past joint 6 is round about its axis
    from yoeo_robot.planning.collision import clearance_at
    from yoeo_robot.planning.robot import load_robot

    robot = load_robot(name)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.home_q + rng.normal(0.0, 0.3, 6)
        tool = robot.fk(q)
        T = np.eye(4)
        T[:3, 3] = tool[:3, 3] + rng.normal(0.0, 0.05, 3)
        box = ObjectBox(T, rng.uniform(0.02, 0.1, 3))
        turned = q.copy()
        turned[5] += np.pi * rng.uniform(0.2, 1.0)
        a, _ = clearance_at(robot, q, box)
        b, _ = clearance_at(robot, turned, box)
        assert a == pytest.approx(b, abs=1e-6)
