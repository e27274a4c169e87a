"""Whole plans: every shipped task on an example object, the segment list, files."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.errors import InputError, SafetyRefusal
from yoeo_robot.planning.examples import example
from yoeo_robot.planning.planner import PlannerConfig, TaskPlan, plan_task
from yoeo_robot.planning.task import load_task
from yoeo_robot.planning.timing import PHASES

TASKS = Path(__file__).resolve().parents[2] / "tasks"
UNSHIPPED_TASKS = Path(__file__).resolve().parents[2] / "unshipped_tasks"
CASES = [
    ("drawer", "drawer"),
    ("drawer", "drawer_no_handle"),
    ("hinge_lid", "hinge_lid"),
    ("hinge_handle", "hinge_handle"),
    ("hinge_door", "hinge_door"),
    ("slider_button", "slider_button"),
    ("hinge_knob", "hinge_knob"),
]


def _tasks_dir(task_name: str) -> Path:
    return TASKS if (TASKS / f"{task_name}.yaml").exists() else UNSHIPPED_TASKS


def _plan(robot, task_name, example_name, **kwargs):
    scene = example(example_name)
    task = load_task(task_name, _tasks_dir(task_name))
    return plan_task(
        task, list(scene.parts), robot, robot.home_q, object_box=scene.object_box, **kwargs
    )


@pytest.mark.parametrize(("task_name", "example_name"), CASES)
def test_each_shipped_task_plans(robot, task_name, example_name):
    plan = _plan(robot, task_name, example_name)
    task = load_task(task_name, _tasks_dir(task_name))
    names = [s.name for s in plan.segments]
    assert names[0] == "prepare" and names[-1] == "retreat"
    assert names.index("approach") < names.index("reach") < names.index("motion")
    assert names.index("motion") < names.index("back_off") < names.index("retreat")
    assert ("grasp" in names) == (task.gripper.at_grasp == "close")
    assert ("release" in names) == task.gripper.release
    moves = plan.moves
    # consecutive moves join at rest; the plan starts and ends at the start state
    np.testing.assert_allclose(moves[0].trajectory.q[0], robot.home_q, atol=1e-9)
    np.testing.assert_allclose(moves[-1].trajectory.q[-1], robot.home_q, atol=1e-9)
    for a, b in itertools.pairwise(moves):
        np.testing.assert_allclose(a.trajectory.q[-1], b.trajectory.q[0], atol=1e-9)
    # the grasp is reached, with the tool where the task says
    np.testing.assert_allclose(robot.fk(plan.q_grasp)[:3, 3], plan.grasp_pose[:3, 3], atol=2e-4)
    s = plan.summary
    assert s.max_velocity_ratio_scaled <= 1.0 + 1e-6
    assert s.max_acceleration_ratio_scaled <= 1.0 + 1e-6
    assert s.peak_joint_speed_ratio <= task.speeds.velocity_scale + 1e-6
    assert s.peak_contact_tool_speed_mps <= task.speeds.contact_tool_speed_mps * 1.05
    assert s.min_table_clearance_m >= 0.01
    assert s.duration_s == pytest.approx(sum(m.duration_s for m in moves))
    traj = plan.trajectory
    assert len(traj) == s.samples
    for move, rng in zip(plan.segments, plan.segment_ranges(), strict=True):
        if rng is not None:
            assert set(traj.phase[rng[0] + 1 : rng[1] + 1].tolist()) == {PHASES.index(move.phase)}


def test_no_handle_falls_back_to_the_top_edge(robot):
    plan = _plan(robot, "drawer", "drawer_no_handle")
    assert plan.handle_index is None
    assert plan.grasp_pose[2, 2] == pytest.approx(-1.0)  # approaching straight down


def test_save_and_load_roundtrip(robot, tmp_path):
    plan = _plan(robot, "drawer", "drawer")
    paths = plan.save(tmp_path / "plan")
    assert sorted(p.name for p in paths.values()) == [
        "plan.json",
        "trajectory.csv",
        "trajectory.npz",
    ]
    with paths["csv"].open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["t_s", "phase", "q1_rad"]
    assert len(rows) == plan.summary.samples + 1
    loaded = TaskPlan.load(tmp_path / "plan")
    assert [s.name for s in loaded.segments] == [s.name for s in plan.segments]
    assert [s.command for s in loaded.segments] == [s.command for s in plan.segments]
    assert [s.closure for s in loaded.segments] == [s.closure for s in plan.segments]
    for a, b in zip(loaded.moves, plan.moves, strict=True):
        np.testing.assert_allclose(a.trajectory.q, b.trajectory.q)
        np.testing.assert_allclose(a.trajectory.qd, b.trajectory.qd)
        assert a.phase == b.phase
        # a replayed plan keeps its force-aware moves (the guarded reach, the compliant motion)
        assert (a.compliant, a.guarded) == (b.compliant, b.guarded)
    assert [s.name for s in loaded.moves if s.guarded] == ["reach"]
    assert [s.name for s in loaded.moves if s.compliant] == ["motion"]
    # a plan saved before the flags existed gets the planner's rule
    data = json.loads(paths["plan"].read_text())
    for item in data["segments"]:
        item.pop("compliant", None)
        item.pop("guarded", None)
    paths["plan"].write_text(json.dumps(data))
    older = TaskPlan.load(tmp_path / "plan")
    assert [(s.name, s.guarded, s.compliant) for s in older.moves] == [
        (s.name, s.guarded, s.compliant) for s in plan.moves
    ]
    np.testing.assert_allclose(loaded.grasp_pose, plan.grasp_pose)
    assert loaded.summary == plan.summary
    assert loaded.object_box is not None
    data = plan.to_dict()
    assert data["segments"][1]["sample_range"][0] == 0
    assert data["parts"][1]["class_name"] == "line_fixed_handle"


def test_load_rejects_a_bad_folder(tmp_path):
    with pytest.raises(InputError):
        TaskPlan.load(tmp_path)


def test_parts_must_be_in_the_base_frame(robot):
    scene = example("drawer")
    camera_parts = [dataclasses.replace(p, frame="camera") for p in scene.parts]
    with pytest.raises(InputError) as info:
        plan_task(load_task("drawer", TASKS), camera_parts, robot, robot.home_q)
    assert "base frame" in info.value.one_line()


def test_start_state_outside_limits_is_refused(robot):
    q = robot.home_q.copy()
    q[2] = np.radians(10.0)
    scene = example("drawer")
    with pytest.raises(InputError) as info:
        plan_task(load_task("drawer", TASKS), list(scene.parts), robot, q)
    assert "joint_3" in info.value.one_line()


def test_out_of_reach_object_is_refused(robot):
    scene = example("drawer")
    far = [dataclasses.replace(p, t=p.t + np.array([1.2, 0.0, 0.0])) for p in scene.parts]
    with pytest.raises(SafetyRefusal) as info:
        plan_task(load_task("drawer", TASKS), far, robot, robot.home_q, table=None)
    assert info.value.exit_code == 4
    assert "grasp alternative(s) tried" in info.value.one_line()


def test_object_box_defaults_to_the_parts(robot):
    scene = example("drawer")
    plan = plan_task(load_task("drawer", TASKS), list(scene.parts), robot, robot.home_q)
    assert "object box derived from the detected parts" in plan.notes


def test_plan_keeps_the_tool_inside_the_drivers_workspace_box(robot):
    from yoeo_robot.planning.collision import WorkspaceBox
    from yoeo_robot.planning.errors import WorkspaceExit

    plan = _plan(robot, "drawer", "drawer")
    tool = np.array([robot.fk(q)[:3, 3] for q in plan.trajectory.q])
    lo, hi = tool.min(axis=0), tool.max(axis=0)
    # a box with room around the whole tool path passes and gives the same plan
    roomy = WorkspaceBox(lo - 0.05, hi + 0.05, margin_m=0.01)
    again = _plan(robot, "drawer", "drawer", workspace=roomy)
    np.testing.assert_allclose(again.trajectory.q, plan.trajectory.q)
    # a ceiling 2 cm below the highest tool position: refused, naming the face and the move
    low = WorkspaceBox(lo - 0.05, np.array([hi[0] + 0.05, hi[1] + 0.05, hi[2] - 0.01]), 0.01)
    assert low.first_exit(tool) is not None
    with pytest.raises(WorkspaceExit) as info:
        _plan(robot, "drawer", "drawer", workspace=low)
    assert info.value.exit_code == 4
    assert "workspace box" in info.value.one_line() and "z = " in info.value.one_line()


def test_workspace_box_from_driver_limits():
    from yoeo_robot.drivers.config import load_driver_config, resolve_driver_config_path
    from yoeo_robot.drivers.safety import SafetyLimits
    from yoeo_robot.planning.collision import WorkspaceBox

    config = load_driver_config(resolve_driver_config_path("mock"))
    limits = SafetyLimits.from_config(config.safety, fk=lambda q: np.eye(4))
    box = WorkspaceBox.from_limits(limits)
    assert box is not None
    np.testing.assert_allclose(box.max_m, config.safety.workspace.max_m)
    assert box.first_exit(np.array([[0.3, 0.0, 0.5]])) is None
    k, face = box.first_exit(np.array([[0.3, 0.0, 0.5], [0.3, 0.0, 1.145]]))
    assert k == 1 and face.startswith("z = 1.145 m > 1.140 m")
    off = dataclasses.replace(limits, workspace_min=None, workspace_max=None)
    assert WorkspaceBox.from_limits(off) is None


def test_the_back_off_shortens_where_the_arm_cannot_follow_it_all(robot, monkeypatch):
    """After the release the hand backs off the task's retreat_m, or as much of it as the arm
    can follow (the end of a lid's lift is often near the edge of its reach); where not even
    the shortest share can be followed, or only the full one is allowed, the plan is
    refused."""
    import yoeo_robot.planning.planner as planner
    from yoeo_robot.planning.errors import PathNotFollowable
    from yoeo_robot.planning.planner import PlannerConfig

    task = load_task("hinge_lid", TASKS).model_copy(update={"retreat_m": 0.12})
    assert task.pre_grasp_m != task.retreat_m  # the reach line is not taken for a back-off
    backs = [s * task.retreat_m for s in PlannerConfig().back_off_shares]
    follow = planner.follow_path
    lengths: list[float] = []
    limit = [0.1]  # the arm follows 10 cm of the 12

    def follow_short(robot_, path, q_first, **kwargs):
        span = float(np.linalg.norm(path.poses[-1][:3, 3] - path.poses[0][:3, 3]))
        if path.kind == "line" and np.isclose(span, backs).any():
            lengths.append(span)
            if span > limit[0] + 1e-9:
                raise PathNotFollowable("too far", index=len(path) - 1, pose=path.poses[-1])
        return follow(robot_, path, q_first, **kwargs)

    monkeypatch.setattr(planner, "follow_path", follow_short)
    scene = example("hinge_lid")

    def plan(config=PlannerConfig()):
        return plan_task(
            task, list(scene.parts), robot, robot.home_q, object_box=scene.object_box,
            config=config,
        )  # fmt: skip

    done = plan()
    back = next(s for s in done.segments if s.name == "back_off")
    assert "0.090 m back" in back.description
    assert lengths[:2] == pytest.approx([0.12, 0.09], abs=1e-6)
    np.testing.assert_allclose(done.moves[-1].trajectory.q[-1], robot.home_q, atol=1e-9)
    with pytest.raises(PathNotFollowable, match="too far"):
        plan(PlannerConfig(back_off_shares=(1.0,)))  # the full back-off only
    limit[0] = 0.01  # not even half of it
    with pytest.raises(PathNotFollowable, match="too far"):
        plan()


def test_the_pre_shape_and_the_face_clearance_reach_the_plan(robot):
    """The drawer task opens the hand to its pre-shape (before the approach and at the
    release) and stands the tool point off the front by its face clearance."""
    task = load_task("drawer", TASKS)
    assert task.gripper.preshape is not None and task.handle is not None
    plan = _plan(robot, "drawer", "drawer")
    by_name = {s.name: s for s in plan.segments}
    assert by_name["prepare"].command == "open"
    assert by_name["prepare"].closure == pytest.approx(task.gripper.preshape)
    assert by_name["release"].closure == pytest.approx(task.gripper.preshape)
    assert by_name["grasp"].closure is None
    scene = example("drawer")
    target = scene.parts[plan.target_index]
    R, t = np.asarray(target.R), np.asarray(target.t)
    front = (R.T @ (plan.grasp_pose[:3, 3] - t))[2] - np.asarray(target.extents)[2] / 2
    assert front >= task.handle.grasp.face_clearance_m - 1e-6
    # without the clearance the tool point sits at the handle, nearer the front
    plain = task.model_copy(
        update={
            "handle": task.handle.model_copy(
                update={"grasp": task.handle.grasp.model_copy(update={"face_clearance_m": None})}
            )
        }
    )
    base = plan_task(plain, list(scene.parts), robot, robot.home_q, object_box=scene.object_box)
    front_plain = (R.T @ (base.grasp_pose[:3, 3] - t))[2] - np.asarray(target.extents)[2] / 2
    assert front_plain < front - 0.01


def test_the_back_off_and_retreat_keep_clear_of_the_moved_part(robot, monkeypatch):
    """After the release the opened drawer stands out of the body box: the planner checks
    the back-off and the retreat against the drawer and its handle where the pull left
    them; where the drawer would reach the start pose itself, the plan ends where the hand
    stands clear of it, and says so."""
    import yoeo_robot.planning.planner as planner_module
    from yoeo_robot.planning.collision import ObjectBox
    from yoeo_robot.planning.policy import resolve_task_poses

    task = load_task("drawer", TASKS)
    scene = example("drawer")
    parts = list(scene.parts)
    poses = resolve_task_poses(task, parts, 0)
    moved = planner_module.moved_part_boxes(task, parts, poses)
    assert [name for name, _ in moved] == ["moved slider_drawer box", "moved line_fixed_handle box"]
    drawer = parts[0]
    shift = moved[0][1].base_T_box[:3, 3] - np.asarray(drawer.t)
    # pulled 0.2 m along the drawer's axis (+z of its frame), turned not at all
    np.testing.assert_allclose(shift, 0.2 * np.asarray(drawer.R)[:, 2], atol=1e-6)
    np.testing.assert_allclose(moved[0][1].base_T_box[:3, :3], drawer.R, atol=1e-9)
    plan = _plan(robot, "drawer", "drawer")  # the real check passes on the example
    assert plan.segments[-1].name == "retreat"

    home_tool = robot.fk(robot.home_q)[:3, 3]

    def in_the_way(task_, parts_, poses_):
        T = np.eye(4)
        T[:3, 3] = home_tool
        return [("moved slider_drawer box", ObjectBox(T, np.array([0.3, 0.3, 0.3])))]

    monkeypatch.setattr(planner_module, "moved_part_boxes", in_the_way)
    from yoeo_robot.planning.collision import clearance_at

    stays = _plan(robot, "drawer", "drawer")
    names = [s.name for s in stays.segments]
    assert "retreat" not in names and names[-1] in ("back_off", "lift")
    assert any("no way back to the start state" in note for note in stays.notes)
    (_, box), *_ = in_the_way(None, None, None)
    after = names.index("release")
    for seg in stays.segments[after + 1 :]:
        assert min(clearance_at(robot, q, box)[0] for q in seg.trajectory.q) > 0.0
    # the start pose is inside the box: going home was refused, not skipped at will
    assert clearance_at(robot, robot.home_q, box)[0] < 0.0
    # what a sim scene is accepted with: such a plan is refused
    with pytest.raises(SafetyRefusal) as info:
        _plan(robot, "drawer", "drawer", config=PlannerConfig(stay_clear=False))
    assert "moved slider_drawer box" in str(info.value)


def test_a_retreat_through_the_moved_part_lifts_the_tool_first(robot, monkeypatch):
    """When the joint move home from the back-off would enter the moved part's box, the
    planner lifts the tool straight up first and goes home from there."""
    import yoeo_robot.planning.planner as planner_module
    from yoeo_robot.planning.collision import ObjectBox
    from yoeo_robot.planning.errors import CollisionRefusal

    plain = _plan(robot, "drawer", "drawer")
    back_off_end = next(s for s in plain.segments if s.name == "back_off").trajectory.q[-1]
    far = np.eye(4)
    far[:3, 3] = 5.0  # out of everything's way: the fake check below decides
    box = ObjectBox(far, np.array([0.01, 0.01, 0.01]))
    monkeypatch.setattr(
        planner_module, "moved_part_boxes", lambda *a: [("moved slider_drawer box", box)]
    )
    real_check = planner_module.check_trajectory

    def check(robot_, trajectory, **kwargs):
        # the moved box stands in the way of the straight retreat from the back-off only
        plain_retreat = np.allclose(trajectory.q[0], back_off_end) and np.allclose(
            trajectory.q[-1], robot.home_q
        )
        if kwargs.get("obstacle_name", "").startswith("moved") and plain_retreat:
            raise CollisionRefusal(
                "in the way", link="fingers", time_s=0.0, obstacle=kwargs["obstacle_name"]
            )
        return real_check(robot_, trajectory, **kwargs)

    monkeypatch.setattr(planner_module, "check_trajectory", check)
    plan = _plan(robot, "drawer", "drawer")
    names = [s.name for s in plan.segments]
    assert names[-2:] == ["lift", "retreat"]
    lift = plan.segments[-2].trajectory
    np.testing.assert_allclose(lift.q[0], back_off_end, atol=1e-9)
    rise = robot.fk(lift.q[-1])[:3, 3] - robot.fk(lift.q[0])[:3, 3]
    np.testing.assert_allclose(rise, [0.0, 0.0, planner_module.LIFT_M], atol=2e-3)
    np.testing.assert_allclose(plan.segments[-1].trajectory.q[0], lift.q[-1], atol=1e-9)
    np.testing.assert_allclose(plan.segments[-1].trajectory.q[-1], robot.home_q, atol=1e-9)


def test_a_pull_whose_grasps_cannot_follow_it_is_tried_with_the_hand_turned_about_the_vertical(
    robot, monkeypatch
):
    """When no straight grasp of a drawer can follow the pull (its wrist would cross the base
    axis), the grasp turned 30 deg about the vertical through its point is tried, each way,
    where asked for (the run's second pass); a turn task (a knob, a lid) is never yawed: its
    motion is about the part's axis."""
    import yoeo_robot.planning.planner as planner_module
    from yoeo_robot.planning.errors import PathNotFollowable

    real_follow = planner_module._follow_task
    yawed = []

    def follow(robot_, task, poses, q_pre, config):
        turned = abs(poses.grasp[:3, 2] @ plain.grasp_pose[:3, 2]) < 0.99
        yawed.append(turned)
        if not turned:
            raise PathNotFollowable("joint_1 would jump 173 deg", index=3)
        return real_follow(robot_, task, poses, q_pre, config)

    plain = _plan(robot, "drawer", "drawer")
    monkeypatch.setattr(planner_module, "_follow_task", follow)
    with pytest.raises(PathNotFollowable):  # without them asked for: refused
        _plan(robot, "drawer", "drawer")
    yawed.clear()
    # the plain grasp, then the run's turned ones, in one call
    yaws = (0.0, *planner_module.YAW_FALLBACK_DEG)
    fallback = planner_module.PlannerConfig(grasp_yaws_deg=yaws)
    plan = _plan(robot, "drawer", "drawer", config=fallback)
    assert any("about the vertical" in note for note in plan.notes)
    assert yawed[-1] and not any(yawed[:-1])
    np.testing.assert_allclose(plan.grasp_pose[:3, 3], plain.grasp_pose[:3, 3], atol=1e-9)
    turn = np.degrees(np.arccos(np.clip(plan.grasp_pose[:3, 2] @ plain.grasp_pose[:3, 2], -1, 1)))
    assert turn == pytest.approx(30.0, abs=1e-6)
    assert abs(plan.grasp_pose[2, 2] - plain.grasp_pose[2, 2]) < 1e-9  # about the vertical
    yawed.clear()
    with pytest.raises(PathNotFollowable):
        _plan(robot, "hinge_lid", "hinge_lid", config=fallback)
    assert not any(yawed)
