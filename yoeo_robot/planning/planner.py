"""A whole task plan as a value: poses, timed segments in order, summary figures, files.

:func:`plan_task` turns a task policy and the detected parts (robot base frame) into a
:class:`TaskPlan`: the segments a driver executes one after the other,

1. ``gripper`` open (or close, for pressing) before moving,
2. ``move`` approach: joint-space move from the start state to the pre-grasp (phase
   ``approach``),
3. ``move`` reach: straight line onto the grasp (phase ``contact``, tool speed capped),
4. ``gripper`` close (unless the task grasps nothing),
5. ``move`` the task's motion: the pull, press or arc (``contact``),
6. ``gripper`` open (release),
7. ``move`` back off: straight line back along the approach (``contact``), the task's
   ``retreat_m`` or as much of it as the arm can follow (``PlannerConfig.back_off_shares``),
8. ``move`` retreat: joint-space move back to the start state (``retreat``); when that would
   sweep through the part the hand moved, a ``move`` lift (straight up, :data:`LIFT_M`)
   comes first; where the way back still meets the moved part (an opened drawer reaching
   the start pose), the plan ends after the lift or the back-off, clear of it (a note says
   so).

Every move starts and ends at rest, so gripper commands run between them with the arm still.
A plan is checked for collisions (table, object box; after the release also the moved part and
its handle where the motion left them, :func:`moved_part_boxes`) and limits before it is
returned; any
refusal is raised, never returned. :meth:`TaskPlan.save` writes ``plan.json`` (everything,
segments with their sample ranges), ``trajectory.npz`` and ``trajectory.csv`` (all moves
joined at 100 Hz with phase labels); :meth:`TaskPlan.load` reads them back.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from yoeo_robot.errors import InputError, SafetyRefusal
from yoeo_robot.parts import PartEstimate
from yoeo_robot.planning.collision import (
    ClearanceReport,
    CollisionConfig,
    ObjectBox,
    Table,
    WorkspaceBox,
    check_trajectory,
    object_box_from_parts,
)
from yoeo_robot.planning.errors import (
    CollisionRefusal,
    DegeneratePath,
    PathNotFollowable,
    WorkspaceExit,
    format_pose,
)
from yoeo_robot.planning.ik import IKConfig, iter_ik_candidates
from yoeo_robot.planning.paths import PathConfig, follow_path, line_path
from yoeo_robot.planning.policy import TaskPoses, choose_target, resolve_task_poses
from yoeo_robot.planning.robot import RobotModel
from yoeo_robot.planning.task import TaskSpec
from yoeo_robot.planning.timing import (
    TimingConfig,
    concatenate,
    joint_line,
    limit_ratios,
    parametrize,
)
from yoeo_robot.trajectory import JointTrajectory

__all__ = [
    "PLAN_FORMAT_VERSION",
    "PlanSummary",
    "PlannerConfig",
    "Segment",
    "TaskPlan",
    "plan_task",
    "withdrawal",
]

PLAN_FORMAT_VERSION = 1


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of every planning stage.

    Attributes:
        ik, path, timing, collision: the stages' own settings.
        grasp_candidates: distinct IK answers tried for the pre-grasp (per grasp flip)
            before the plan is refused.
        try_flipped_grasp: also try the grasp turned 180 deg about the approach axis.
        grasp_yaws_deg: for a task whose motion is a line (a pull), the turns of the grasp
            about the vertical through its point tried, in order [deg] (a turn task always
            takes the plain grasp, 0): a pull toward the arm's base whose wrist would cross
            the base axis passes it beside turned (the run asks for the turned ones,
            :data:`YAW_FALLBACK_DEG`, once every candidate part has been refused plain).
        back_off_shares: the straight back-off after the release runs the task's
            ``retreat_m``, or, where the arm cannot follow that far (the end of a lid's lift
            is often near the edge of its reach), these shares of it, longest first: the
            hand has let go, and the joint-space retreat after it is checked for collisions
            like every move.
        stay_clear: where no way back to the start state keeps clear of the part the hand
            moved, end the plan after the lift or the back-off (True), or refuse it (False:
            what a sim scene is accepted with, so that a seed's scenes stay those it gave
            before this fallback).
    """

    ik: IKConfig = field(default_factory=IKConfig)
    path: PathConfig = field(default_factory=PathConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    collision: CollisionConfig = field(default_factory=CollisionConfig)
    grasp_candidates: int = 4
    try_flipped_grasp: bool = True
    grasp_yaws_deg: tuple[float, ...] = (0.0,)
    back_off_shares: tuple[float, ...] = (1.0, 0.75, 0.5)
    stay_clear: bool = True


@dataclass(frozen=True)
class Segment:
    """One step of a plan.

    Attributes:
        kind: ``move`` (a trajectory to stream) or ``gripper`` (a command, arm at rest).
        name: ``approach``, ``reach``, ``motion``, ``back_off``, ``lift``, ``retreat`` for moves;
            ``prepare``, ``grasp``, ``release`` for gripper commands.
        description: one line for humans.
        trajectory: the move's 100 Hz trajectory (``None`` for gripper commands).
        command: ``open`` or ``close`` for gripper commands (``None`` for moves).
        closure: the closure an ``open`` goes to (the task's pre-shape; ``None``: fully
            open).
        phase: ``approach`` / ``contact`` / ``retreat`` for moves.
        compliant: the move is a constrained motion of the held part: the driver may let the
            tool yield to the force across its path (``control.compliance``).
        guarded: the move is the reach onto a grasp the hand closes on: the driver may end
            it at contact (``control.guard``).
    """

    kind: str
    name: str
    description: str
    trajectory: JointTrajectory | None = None
    command: str | None = None
    phase: str | None = None
    closure: float | None = None
    compliant: bool = False
    guarded: bool = False

    @property
    def duration_s(self) -> float:
        return 0.0 if self.trajectory is None else self.trajectory.duration_s


@dataclass(frozen=True)
class PlanSummary:
    """Figures of a plan.

    Attributes:
        duration_s: total time of all moves [s] (gripper actions not included).
        peak_joint_speed_ratio: max |qd| / the arm's velocity limit over all samples.
        peak_joint_speed_joint: the joint where it occurs.
        peak_joint_acceleration_ratio: max |qdd| / the arm's acceleration limit.
        max_velocity_ratio_scaled, max_acceleration_ratio_scaled: the same against the
            scaled limits TOPP-RA was given, from the 1 kHz re-check (<= 1).
        peak_contact_tool_speed_mps: fastest tool speed during contact moves [m/s].
        min_table_clearance_m: closest approach of a checked link to the table [m].
        min_object_clearance_m: closest approach to the object box outside the exemptions.
        samples: number of 100 Hz samples.
    """

    duration_s: float
    peak_joint_speed_ratio: float
    peak_joint_speed_joint: str
    peak_joint_acceleration_ratio: float
    max_velocity_ratio_scaled: float
    max_acceleration_ratio_scaled: float
    peak_contact_tool_speed_mps: float
    min_table_clearance_m: float
    min_object_clearance_m: float
    samples: int


@dataclass(frozen=True)
class TaskPlan:
    """A checked plan, ready for a driver (see the module docstring for the segment order).

    Poses are ``base_T_tool`` (4,4) in the robot base frame; joint vectors are Kinova API
    angles [rad].
    """

    task: str
    robot: str
    target_index: int
    target_class: str
    handle_index: int | None
    parts: tuple[dict, ...]
    q_start: np.ndarray
    q_grasp: np.ndarray
    grasp_pose: np.ndarray
    pre_grasp_pose: np.ndarray
    motion_poses: np.ndarray
    retreat_pose: np.ndarray
    joint_axis: np.ndarray
    joint_origin: np.ndarray
    segments: tuple[Segment, ...]
    summary: PlanSummary
    table: Table | None
    object_box: ObjectBox | None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def moves(self) -> list[Segment]:
        return [s for s in self.segments if s.kind == "move"]

    @property
    def trajectory(self) -> JointTrajectory:
        """All moves joined (100 Hz, phase labels), as streamed between gripper commands."""
        return concatenate([s.trajectory for s in self.moves])

    def segment_ranges(self) -> list[tuple[int, int] | None]:
        """Per segment, its [first, last] sample index in :attr:`trajectory` (None for
        gripper commands, which happen at the sample where the previous move ended)."""
        ranges: list[tuple[int, int] | None] = []
        cursor = 0
        first = True
        for seg in self.segments:
            if seg.trajectory is None:
                ranges.append(None)
                continue
            n = len(seg.trajectory)
            start = cursor if first else cursor - 1
            end = start + n - 1
            ranges.append((start, end))
            cursor = end + 1
            first = False
        return ranges

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (angles also in degrees for humans)."""
        segments = []
        for seg, rng in zip(self.segments, self.segment_ranges(), strict=True):
            item: dict = {"kind": seg.kind, "name": seg.name, "description": seg.description}
            if seg.kind == "gripper":
                item["command"] = seg.command
                if seg.closure is not None:
                    item["closure"] = seg.closure
            else:
                assert seg.trajectory is not None and rng is not None
                item.update(
                    phase=seg.phase,
                    sample_range=list(rng),
                    duration_s=seg.duration_s,
                    q_from_deg=np.degrees(seg.trajectory.q[0]).tolist(),
                    q_to_deg=np.degrees(seg.trajectory.q[-1]).tolist(),
                    compliant=seg.compliant,
                    guarded=seg.guarded,
                )
            segments.append(item)
        return {
            "format_version": PLAN_FORMAT_VERSION,
            "task": self.task,
            "robot": self.robot,
            "frame": "base",
            "target_index": self.target_index,
            "target_class": self.target_class,
            "handle_index": self.handle_index,
            "parts": list(self.parts),
            "q_start_rad": self.q_start.tolist(),
            "q_start_deg": np.degrees(self.q_start).tolist(),
            "q_grasp_rad": self.q_grasp.tolist(),
            "grasp_pose": self.grasp_pose.tolist(),
            "pre_grasp_pose": self.pre_grasp_pose.tolist(),
            "motion_poses": self.motion_poses.tolist(),
            "retreat_pose": self.retreat_pose.tolist(),
            "joint_axis": self.joint_axis.tolist(),
            "joint_origin": self.joint_origin.tolist(),
            "table_height_m": None if self.table is None else self.table.height_m,
            "object_box": None if self.object_box is None else self.object_box.to_dict(),
            "segments": segments,
            "summary": {k: getattr(self.summary, k) for k in self.summary.__dataclass_fields__},
            "notes": list(self.notes),
            "trajectory_files": {"npz": "trajectory.npz", "csv": "trajectory.csv"},
        }

    def save(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``plan.json``, ``trajectory.npz`` and ``trajectory.csv`` into ``out_dir``."""
        from yoeo_robot.console import to_jsonable

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {
            "plan": out / "plan.json",
            "npz": out / "trajectory.npz",
            "csv": out / "trajectory.csv",
        }
        traj = self.trajectory
        traj.save_npz(paths["npz"])
        _write_csv(paths["csv"], traj)
        paths["plan"].write_text(
            json.dumps(to_jsonable(self.to_dict()), indent=1) + "\n", encoding="utf-8"
        )
        return paths

    @classmethod
    def load(cls, folder: str | Path) -> TaskPlan:
        """Read a plan written by :meth:`save`. Raises :class:`InputError` on a bad folder."""
        folder = Path(folder)
        plan_path = folder / "plan.json"
        try:
            data = json.loads(plan_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError("plan file not found", path=plan_path) from None
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"cannot read plan: {exc}", path=plan_path) from None
        if data.get("format_version") != PLAN_FORMAT_VERSION:
            raise InputError(
                f"unsupported plan format {data.get('format_version')!r} "
                f"(this version reads {PLAN_FORMAT_VERSION})",
                path=plan_path,
                key="format_version",
            )
        npz = folder / data["trajectory_files"]["npz"]
        try:
            traj = JointTrajectory.load_npz(npz)
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"cannot read trajectory: {exc}", path=npz) from None
        segments = []
        # a plan saved without the force-aware flags gets the planner's rule: the reach onto
        # a grasp the hand closes on is guarded, the motion after it compliant
        closes = any(
            item["kind"] == "gripper" and item["name"] == "grasp" and item["command"] == "close"
            for item in data["segments"]
        )
        for item in data["segments"]:
            if item["kind"] == "gripper":
                segments.append(
                    Segment(
                        "gripper",
                        item["name"],
                        item["description"],
                        command=item["command"],
                        closure=item.get("closure"),
                    )
                )
                continue
            start, end = item["sample_range"]
            if not 0 <= start <= end < len(traj):
                raise InputError(
                    f"segment {item['name']!r} sample range {start}..{end} outside the "
                    f"trajectory's {len(traj)} samples",
                    path=plan_path,
                    key="segments",
                )
            piece = JointTrajectory(
                t=traj.t[start : end + 1] - traj.t[start],
                q=traj.q[start : end + 1],
                qd=traj.qd[start : end + 1],
                qdd=traj.qdd[start : end + 1],
                dt=traj.dt,
                phase=None if traj.phase is None else traj.phase[start : end + 1],
                phase_names=traj.phase_names,
            )
            segments.append(
                Segment(
                    "move",
                    item["name"],
                    item["description"],
                    piece,
                    phase=item["phase"],
                    compliant=bool(item.get("compliant", closes and item["name"] == "motion")),
                    guarded=bool(item.get("guarded", closes and item["name"] == "reach")),
                )
            )
        box = data.get("object_box")
        return cls(
            task=data["task"],
            robot=data["robot"],
            target_index=int(data["target_index"]),
            target_class=data["target_class"],
            handle_index=data.get("handle_index"),
            parts=tuple(data["parts"]),
            q_start=np.asarray(data["q_start_rad"], dtype=float),
            q_grasp=np.asarray(data["q_grasp_rad"], dtype=float),
            grasp_pose=np.asarray(data["grasp_pose"], dtype=float),
            pre_grasp_pose=np.asarray(data["pre_grasp_pose"], dtype=float),
            motion_poses=np.asarray(data["motion_poses"], dtype=float),
            retreat_pose=np.asarray(data["retreat_pose"], dtype=float),
            joint_axis=np.asarray(data["joint_axis"], dtype=float),
            joint_origin=np.asarray(data["joint_origin"], dtype=float),
            segments=tuple(segments),
            summary=PlanSummary(
                **{k: (np.inf if v is None else v) for k, v in data["summary"].items()}
            ),
            table=None if data["table_height_m"] is None else Table(float(data["table_height_m"])),
            object_box=None if box is None else ObjectBox.from_dict(box),
            notes=tuple(data.get("notes", ())),
        )


def _write_csv(path: Path, traj: JointTrajectory) -> None:
    n = traj.n_joints
    header = (
        ["t_s", "phase"]
        + [f"q{i + 1}_rad" for i in range(n)]
        + [f"qd{i + 1}_rad_s" for i in range(n)]
        + [f"qdd{i + 1}_rad_s2" for i in range(n)]
    )
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for k in range(len(traj)):
            phase = traj.phase_names[traj.phase[k]] if traj.phase is not None else ""
            writer.writerow(
                [f"{traj.t[k]:.3f}", phase]
                + [f"{v:.9g}" for v in traj.q[k]]
                + [f"{v:.9g}" for v in traj.qd[k]]
                + [f"{v:.9g}" for v in traj.qdd[k]]
            )


@dataclass
class _Attempt:
    """Joint paths of one grasp choice, before timing."""

    poses: TaskPoses
    q_pre: np.ndarray
    reach: np.ndarray
    motion: np.ndarray
    back_off: np.ndarray
    back_off_m: float


YAW_FALLBACK_DEG = (30.0, -30.0)
"""The grasp turns about the vertical the run tries on a pull once the plain grasps of every
candidate part were refused [deg]."""

LIFT_M = 0.10
"""How far the tool rises straight up after the back-off when the retreat from there would
sweep through the part the hand moved [m]."""


def _follow_task(
    robot: RobotModel,
    task: TaskSpec,
    poses: TaskPoses,
    q_pre: np.ndarray,
    config: PlannerConfig,
) -> _Attempt:
    reach_path = line_path(poses.pre_grasp, poses.grasp[:3, 2], task.pre_grasp_m, config.path)
    reach = follow_path(robot, reach_path, q_pre, ik_config=config.ik, config=config.path)
    motion = follow_path(robot, poses.motion, reach[-1], ik_config=config.ik, config=config.path)
    release = poses.motion.poses[-1]

    def backed_off(length: float) -> _Attempt:
        path = line_path(release, -release[:3, 2], length, config.path)
        back_off = follow_path(robot, path, motion[-1], ik_config=config.ik, config=config.path)
        return _Attempt(poses, q_pre, reach, motion, back_off, length)

    *longer, shortest = config.back_off_shares
    for share in longer:
        try:
            return backed_off(share * task.retreat_m)
        except PathNotFollowable:
            continue
    return backed_off(shortest * task.retreat_m)


def _time_and_check(
    robot: RobotModel,
    task: TaskSpec,
    attempt: _Attempt,
    q_start: np.ndarray,
    table: Table | None,
    box: ObjectBox | None,
    config: PlannerConfig,
    workspace: WorkspaceBox | None = None,
    moved: Sequence[tuple[str, ObjectBox]] = (),
) -> tuple[list[Segment], list[float], list[ClearanceReport]]:
    timing = replace(
        config.timing,
        velocity_scale=task.speeds.velocity_scale,
        acceleration_scale=task.speeds.acceleration_scale,
        contact_tool_speed_mps=task.speeds.contact_tool_speed_mps,
    )
    cap = timing.contact_tool_speed_mps
    gripper = task.gripper
    steps: list[tuple[str, str, str, np.ndarray | None, str | None]] = [
        (
            "gripper",
            "prepare",
            f"{gripper.before_approach} the gripper"
            + (
                f" to its pre-shape (closure {gripper.preshape:.2f})"
                if gripper.before_approach == "open" and gripper.preshape is not None
                else ""
            ),
            None,
            gripper.before_approach,
        ),
        (
            "move",
            "approach",
            "joint move from the start state to the pre-grasp",
            joint_line(q_start, attempt.q_pre),
            "approach",
        ),
        (
            "move",
            "reach",
            f"straight {task.pre_grasp_m:.3f} m onto the grasp",
            attempt.reach,
            "contact",
        ),
    ]
    if gripper.at_grasp == "close":
        steps.append(("gripper", "grasp", "close the gripper on the part", None, "close"))
    motion = task.motion
    along = "joint axis" if motion.axis == "joint" else "axis"
    what = (
        f"{motion.distance_m:.3f} m line along the {along}"
        if motion.type == "line"
        else f"{math.degrees(abs(attempt.poses.angle_rad)):.1f} deg arc about the joint line"
    )
    steps.append(("move", "motion", f"{task.name}: {what}", attempt.motion, "contact"))
    if gripper.release:
        to = "" if gripper.preshape is None else f" to its pre-shape ({gripper.preshape:.2f})"
        steps.append(("gripper", "release", f"open the gripper{to}", None, "open"))
    steps += [
        (
            "move",
            "back_off",
            f"straight {attempt.back_off_m:.3f} m back along the approach",
            attempt.back_off,
            "contact",
        ),
        (
            "move",
            "retreat",
            "joint move back to the start state",
            joint_line(attempt.back_off[-1], q_start),
            "retreat",
        ),
    ]
    segments: list[Segment] = []
    ratios: list[float] = []
    reports: list[ClearanceReport] = []
    clock = 0.0

    def timed_move(name: str, description: str, waypoints: np.ndarray, phase: str) -> None:
        nonlocal clock
        timed = parametrize(
            robot,
            waypoints,
            phase=phase,
            tool_speed_cap_mps=cap if phase == "contact" else None,
            config=timing,
        )
        if workspace is not None:
            _check_workspace(robot, timed.trajectory, workspace, name, clock)
        report = check_trajectory(
            robot,
            timed.trajectory,
            table=table,
            object_box=box,
            config=config.collision,
            time_offset_s=clock,
        )
        if name in ("back_off", "lift", "retreat"):
            # the part the hand moved stands where the motion left it (out of the body box):
            # no arm link may enter its box (an estimate moved by the planned motion) on the
            # way out. On the back-off the fingers, which have just let go of it, are left
            # out (their wide cylinder grazed the estimate on most refused plans, without a
            # strike there); on the lift and the retreat they count: there they had swept
            # opened drawers shut again
            exempt = ("fingers",) if name == "back_off" else ()
            touching = replace(config.collision, object_clearance_m=0.0, box_exempt_links=exempt)
            for what, moved_box in moved:
                check_trajectory(
                    robot,
                    timed.trajectory,
                    table=None,
                    object_box=moved_box,
                    config=touching,
                    time_offset_s=clock,
                    obstacle_name=what,
                )
        clock += timed.trajectory.duration_s
        closes = gripper.at_grasp == "close"
        segments.append(
            Segment(
                "move",
                name,
                description,
                timed.trajectory,
                phase=phase,
                compliant=closes and name == "motion",
                guarded=closes and name == "reach",
            )
        )
        ratios.extend([timed.max_velocity_ratio, timed.max_acceleration_ratio])
        reports.append(report)

    for kind, name, description, waypoints, extra in steps:
        if kind == "gripper":
            closure = gripper.preshape if extra == "open" else None
            segments.append(Segment("gripper", name, description, command=extra, closure=closure))
            continue
        assert waypoints is not None and extra is not None
        mark = (clock, len(segments), len(ratios), len(reports))
        try:
            timed_move(name, description, waypoints, extra)
        except DegeneratePath:
            if name in ("approach", "retreat"):
                continue  # already there: nothing to move
            raise
        except CollisionRefusal as exc:
            # a retreat that would sweep through the part the hand moved: lift the tool
            # straight up first, then go back; where the way back still meets it (an opened
            # drawer reaching the start pose), the arm stays where it stands, clear of it
            if name != "retreat" or not _meets_moved_part(exc):
                raise
            del segments[mark[1] :], ratios[mark[2] :], reports[mark[3] :]
            clock = mark[0]
            _lift_then_retreat(robot, attempt.back_off[-1], q_start, config, timed_move, exc)
    return segments, ratios, reports


def _meets_moved_part(exc: CollisionRefusal) -> bool:
    """Whether the refusal is for a box of the part the hand moved (:func:`moved_part_boxes`)."""
    return str(exc.obstacle).startswith("moved")


def _lift_then_retreat(
    robot: RobotModel,
    start: np.ndarray,
    q_start: np.ndarray,
    config: PlannerConfig,
    timed_move: Callable[[str, str, np.ndarray, str], None],
    refusal: CollisionRefusal,
) -> None:
    """After the retreat from ``start`` (the back-off's end) was refused for the moved part
    (``refusal``): the tool rises :data:`LIFT_M`, then goes back to ``q_start``. Where the
    arm cannot follow the lift, or the lift or the way back meets the moved part too, the
    plan ends without going back (after the lift, or at the back-off's end: the hand has let
    go and stands clear; a start pose inside the opened part's box cannot be reached), or,
    with ``config.stay_clear`` off, the refusal is raised."""

    up = line_path(robot.fk(start), np.array([0.0, 0.0, 1.0]), LIFT_M, config.path)
    try:
        lift = follow_path(robot, up, start, ik_config=config.ik, config=config.path)
    except PathNotFollowable:
        if config.stay_clear:
            return
        raise refusal from None
    for name, description, waypoints in (
        ("lift", f"straight {LIFT_M:.2f} m up, clear of the moved part", lift),
        ("retreat", "joint move back to the start state", joint_line(lift[-1], q_start)),
    ):
        try:
            timed_move(name, description, waypoints, "retreat")
        except CollisionRefusal as exc:
            if config.stay_clear and _meets_moved_part(exc):
                return
            raise


WITHDRAWAL_NAMES = {"reach": "withdraw", "approach": "return"}
"""The moves of a withdrawal (:func:`withdrawal`), by the plan move each one reverses."""


def _reversed(trajectory: JointTrajectory) -> JointTrajectory:
    """``trajectory`` run backwards (same times; velocities negated)."""
    return replace(
        trajectory,
        q=trajectory.q[::-1].copy(),
        qd=-trajectory.qd[::-1],
        qdd=trajectory.qdd[::-1].copy(),
        phase=None if trajectory.phase is None else trajectory.phase[::-1].copy(),
    )


def withdrawal(plan: TaskPlan) -> tuple[Segment, ...]:
    """The way back from a plan's grasp to its start, for a grasp that closed on nothing:
    the fingers open to the plan's pre-shape, then the plan's reach and approach run
    backwards (``withdraw``, ``return``): the path the arm came along, every pose of it
    checked with the plan, so the way out needs no new check."""
    opening = next((s for s in plan.segments if s.kind == "gripper" and s.command == "open"), None)
    closure = None if opening is None else opening.closure
    out = [Segment("gripper", "let_go", "open the fingers again", command="open", closure=closure)]
    for name in ("reach", "approach"):
        move = next((s for s in plan.segments if s.name == name and s.kind == "move"), None)
        if move is None or move.trajectory is None:
            continue
        out.append(
            Segment(
                "move",
                WITHDRAWAL_NAMES[name],
                f"the {name} backwards",
                _reversed(move.trajectory),
                phase="retreat",
            )
        )
    return tuple(out)


def moved_part_boxes(
    task: TaskSpec, parts: Sequence[PartEstimate], poses: TaskPoses
) -> list[tuple[str, ObjectBox]]:
    """The boxes of the part the closed hand moved, and of the handle it held, where the
    task's motion leaves them (the hand's rigid motion from the grasp to the release applied
    to their estimated boxes): obstacles of the back-off and the retreat, which the body box
    does not cover (an opened drawer stands out of it). None when the hand holds nothing."""
    if task.gripper.at_grasp != "close":
        return []
    moved = np.asarray(poses.motion.poses[-1], float) @ np.linalg.inv(poses.grasp)
    out: list[tuple[str, ObjectBox]] = []
    for i in (poses.target_index, poses.handle_index):
        if i is None:
            continue
        part = parts[i]
        box = ObjectBox(moved @ part.pose, np.asarray(part.extents))
        out.append((f"moved {part.class_name} box", box))
    return out


def _check_workspace(
    robot: RobotModel,
    trajectory: JointTrajectory,
    workspace: WorkspaceBox,
    name: str,
    time_offset_s: float,
) -> None:
    """Raise :class:`WorkspaceExit` at the first sample whose tool centre leaves the box."""
    points = np.array([robot.fk(q)[:3, 3] for q in trajectory.q])
    found = workspace.first_exit(points)
    if found is None:
        return
    k, face = found
    t = time_offset_s + float(trajectory.t[k])
    raise WorkspaceExit(
        f"the {name} move takes the tool out of the driver's workspace box at t = {t:.2f} s: "
        f"{face} (box {np.round(workspace.min_m, 3).tolist()} .. "
        f"{np.round(workspace.max_m, 3).tolist()} m less {workspace.margin_m * 1000:.0f} mm)",
        time_s=t,
        position_m=points[k],
    )


def _summary(
    robot: RobotModel,
    segments: list[Segment],
    ratios: list[float],
    reports: list[ClearanceReport],
) -> PlanSummary:
    moves = [s for s in segments if s.trajectory is not None]
    traj = concatenate([s.trajectory for s in moves])
    rv, ra, jv, _ = limit_ratios(traj.qd, traj.qdd, robot.velocity_limit, robot.acceleration_limit)
    tool_speed = 0.0
    for seg in moves:
        if seg.phase != "contact":
            continue
        points = np.array([robot.fk(q)[:3, 3] for q in seg.trajectory.q])
        if len(points) > 1:
            speeds = np.linalg.norm(np.diff(points, axis=0), axis=1) / seg.trajectory.dt
            tool_speed = max(tool_speed, float(speeds.max()))
    return PlanSummary(
        duration_s=traj.duration_s,
        peak_joint_speed_ratio=rv,
        peak_joint_speed_joint=robot.joint_names[jv],
        peak_joint_acceleration_ratio=ra,
        max_velocity_ratio_scaled=max(ratios[0::2]),
        max_acceleration_ratio_scaled=max(ratios[1::2]),
        peak_contact_tool_speed_mps=tool_speed,
        min_table_clearance_m=min(r.min_table_clearance_m for r in reports),
        min_object_clearance_m=min(r.min_object_clearance_m for r in reports),
        samples=len(traj),
    )


SAME_PATH_RAD = 1e-3
"""Two grasp choices whose joint paths agree in joints 1-5 to this [rad] sweep the same
volume: everything past joint 6 (the hand, the finger envelope, the tool point) is round
about its axis and joint 6 turns without limits."""


def _same_arm_path(a: _Attempt, b: _Attempt) -> bool:
    """Whether two attempts move joints 1-5 alike (the flipped grasp of a refused one:
    the same collisions and workspace exits, so it is not timed and checked again)."""
    for x, y in (
        (a.q_pre, b.q_pre),
        (a.reach, b.reach),
        (a.motion, b.motion),
        (a.back_off, b.back_off),
    ):
        x, y = np.atleast_2d(x), np.atleast_2d(y)
        if x.shape != y.shape or np.abs(x[:, :5] - y[:, :5]).max() > SAME_PATH_RAD:
            return False
    return True


def plan_task(
    task: TaskSpec,
    parts: list[PartEstimate],
    robot: RobotModel,
    q_start: np.ndarray,
    *,
    table: Table | None = Table(),
    object_box: ObjectBox | None = None,
    target_index: int | None = None,
    config: PlannerConfig = PlannerConfig(),
    workspace: WorkspaceBox | None = None,
) -> TaskPlan:
    """Plan ``task`` on the detected ``parts`` (robot base frame) from joint state
    ``q_start`` (API angles [rad]).

    ``table`` is the table plane (``None``: no table check); ``object_box`` the object's box
    (``None``: the box around all detected parts); ``workspace`` the driver's tool box
    (``None``: not checked here; the driver checks it again). ``target_index`` picks the part
    explicitly (else the best-scoring part of the task's class). Grasp alternatives
    (distinct IK answers, the flipped grasp) are tried in turn; the first that can be
    followed, timed and checked wins.

    Raises :class:`InputError` for unusable parts (wrong frame, no part of the class) and a
    :class:`SafetyRefusal` subclass (exit 4) when no alternative is safe: the error of the
    first alternative is raised, with the number of alternatives tried.
    """
    if not parts:
        raise InputError("no parts to plan on", key="parts")
    frames = sorted({p.frame for p in parts})
    if frames != ["base"]:
        raise InputError(
            f"parts must be in the robot base frame, got frame(s) {', '.join(frames)} "
            "(transform them with PartEstimate.transformed(base_T_camera, 'base'))",
            key="parts",
        )
    q_start = np.asarray(q_start, dtype=float).reshape(robot.n_joints)
    if not robot.within_limits(q_start):
        raise InputError(
            "start state outside the joint limits: " + "; ".join(robot.limit_violations(q_start)),
            key="q_start",
        )
    index = choose_target(task, parts, target_index)
    box = object_box if object_box is not None else object_box_from_parts(parts, parts[index])
    notes: list[str] = []
    if object_box is None:
        notes.append("object box derived from the detected parts")
    flips = [False, True] if config.try_flipped_grasp else [False]
    # a pull only: a turn's axis is the part's, which a yawed hand would leave
    yaw_deg = config.grasp_yaws_deg if task.motion.type == "line" else (0.0,)
    yaws = [math.radians(a) for a in yaw_deg]
    first_error: SafetyRefusal | None = None
    tried = 0
    refused: list[_Attempt] = []  # refused for a collision or the workspace, before timing
    for yaw, flip in ((yaw, flip) for yaw in yaws for flip in flips):
        poses = resolve_task_poses(
            task, parts, index, flip=flip, yaw_rad=yaw, path_config=config.path
        )
        # lazily: the further IK answers are searched only if the first one fails
        candidates = iter_ik_candidates(
            robot, poses.pre_grasp, q_start, config.grasp_candidates, config.ik
        )
        while True:
            try:
                candidate = next(candidates)
            except StopIteration:
                break
            except SafetyRefusal as exc:
                tried += 1
                first_error = first_error or exc
                break
            tried += 1
            attempt = None
            try:
                attempt = _follow_task(robot, task, poses, candidate.q, config)
                if flip and any(_same_arm_path(attempt, done) for done in refused):
                    continue  # the refused arm path again, the hand turned about joint 6
                segments, ratios, reports = _time_and_check(
                    robot,
                    task,
                    attempt,
                    q_start,
                    table,
                    box,
                    config,
                    workspace,
                    moved=moved_part_boxes(task, parts, poses),
                )
            except SafetyRefusal as exc:
                first_error = first_error or exc
                timed = isinstance(exc, CollisionRefusal | WorkspaceExit)
                if timed and attempt is not None and not flip:
                    refused.append(attempt)
                continue
            last = [seg for seg in segments if seg.kind == "move"][-1]
            assert last.trajectory is not None
            if not np.allclose(last.trajectory.q[-1], q_start, atol=1e-6):
                notes.append(
                    "no way back to the start state clear of the moved part: the arm stays "
                    f"where the {last.name.replace('_', '-')} ends"
                )
            if flip:
                notes.append("grasp turned 180 deg about the approach axis")
            if yaw:
                notes.append(f"grasp turned {math.degrees(yaw):+.0f} deg about the vertical")
            return TaskPlan(
                task=task.name,
                robot=robot.name,
                target_index=index,
                target_class=task.target_class,
                handle_index=poses.handle_index,
                parts=tuple(p.to_dict() for p in parts),
                q_start=q_start,
                q_grasp=attempt.reach[-1],
                grasp_pose=poses.grasp,
                pre_grasp_pose=poses.pre_grasp,
                motion_poses=poses.motion.poses,
                retreat_pose=poses.retreat,
                joint_axis=poses.joint_axis,
                joint_origin=poses.joint_origin,
                segments=tuple(segments),
                summary=_summary(robot, segments, ratios, reports),
                table=table,
                object_box=box,
                notes=tuple(notes),
            )
    assert first_error is not None
    first_error.message = (
        f"{first_error.message} (task {task.name!r}, grasp at "
        f"{format_pose(resolve_task_poses(task, parts, index).grasp)}; "
        f"{tried} grasp alternative(s) tried)"
    )
    first_error.args = (first_error.message,)
    raise first_error
