"""``yoeo-robot run``: capture -> segment -> perceive -> target -> plan -> safety -> record ->
confirm -> execute -> check, with a run record of every stage.

:func:`~yoeo_robot.run.resources.prepare` loads what stays the same between runs (the
*setup*, timed apart and never part of the capture-to-motion latency). :func:`run_once`
does one pass through the stages (:mod:`~yoeo_robot.run.stages`) into a
:class:`~yoeo_robot.runs.RunRecord`; :func:`run_task` is both for one command. This module
only orders, times and records the stages; what each writes into the record and the
report is :mod:`~yoeo_robot.run.report`.

Frames: the capture, segmentation and perception work in the camera frame; the table,
object box, parts handed to the planner, plan and checks are in the robot base frame,
reached through the calibration's ``base_T_camera``.

Every stage is timed (``timings_ms``) and logged to ``events.jsonl``; ``result.json`` says
``running`` from the start. Each stage's outputs go to the record as it ends (the large
arrays through the record's writer thread), and the ``record`` stage waits for them and
checks that the disk takes what the motion will add, before the arm moves (exit 3 when it
cannot: nothing moved). A stage that fails raises one of the project's errors; the run
then records ``status`` (``failed``, ``refused``, ``interrupted``), the stage where it stopped
(``stopped_at``), the one-line error and its exit code in ``result.json``, then draws the
pictures of what it had, and the caller re-raises. A second Ctrl-C while the record is
being finished does not cut it short (it skips the pictures).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.errors import Interrupted, RuntimeFailure, SafetyRefusal, YoeoError
from yoeo_robot.geometry import make_T
from yoeo_robot.run import stages
from yoeo_robot.run.config import RunConfig
from yoeo_robot.run.obstacles import PANEL_CLASSES, collision_box
from yoeo_robot.run.report import (
    TRACEBACK_FILE,
    finish_record,
    parts_summary,
    plan_summary,
    record_capture,
    record_execution,
    record_plan,
    record_predictions,
    record_segmentation,
    segmentation_summary,
    settle_record,
    stage_category,
    status_of,
    target_summary,
    warn_incomplete,
)
from yoeo_robot.run.resources import RunResources, driver_config_for, prepare
from yoeo_robot.run.targets import target_candidates
from yoeo_robot.runs import RecordError, RunRecord

if TYPE_CHECKING:
    from yoeo_robot.capture.base import Capture
    from yoeo_robot.drivers.base import ArmDriver
    from yoeo_robot.parts import PartEstimate
    from yoeo_robot.planning.collision import ObjectBox
    from yoeo_robot.planning.planner import TaskPlan
    from yoeo_robot.run.execute import SegmentRun
    from yoeo_robot.segmentation.base import Segmentation
    from yoeo_robot.simcheck import ExecutedSegment

__all__ = [
    "LATENCY_STAGES",
    "STAGES",
    "RunOutcome",
    "RunResources",
    "StageTimer",
    "driver_config_for",
    "prepare",
    "record_setup",
    "run_once",
    "run_task",
    "status_of",
]

STAGES = (
    "setup",
    "connect",
    "scene",
    "capture",
    "segment",
    "perceive",
    "target",
    "plan",
    "safety",
    "record",
    "confirm",
    "execute",
    "check",
)
LATENCY_STAGES = ("capture", "segment", "perceive", "target", "plan", "safety", "record")
"""The stages between the start of the capture and the first command to the arm."""


@dataclass
class RunOutcome:
    """One run's result.

    Attributes:
        status: ``ok``, ``failed``, ``refused`` or ``interrupted``.
        exit_code: the CLI exit code (0 for ok).
        stopped_at: the stage that failed (None when every stage passed).
        error: the error raised (None for ok).
        report: the JSON-ready summary (also ``result.json``).
        run_dir: the run record folder (None for a replay whose record could not be read).
    """

    status: str
    exit_code: int
    stopped_at: str | None
    error: BaseException | None
    report: dict[str, Any]
    run_dir: Path | None


class StageTimer:
    """Times stages and logs their start, end and errors to the run record; ``current`` is
    the stage running (after an error: the stage it stopped at)."""

    def __init__(self, record: RunRecord) -> None:
        self.record = record
        self.timings_ms: dict[str, float] = {}
        self.current: str | None = None
        self.marks: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str, **info: Any) -> Iterator[None]:
        self.current = name
        self.record.event(name, "start", **info)
        start = time.perf_counter()
        self.marks[f"{name}_start"] = start
        try:
            yield
        except BaseException as exc:
            self.timings_ms[name] = (time.perf_counter() - start) * 1e3
            text = exc.one_line() if isinstance(exc, YoeoError) else f"{type(exc).__name__}: {exc}"
            self.record.event(name, "error", error=text, type=type(exc).__name__)
            raise
        self.timings_ms[name] = (time.perf_counter() - start) * 1e3
        self.record.event(name, "end", ms=round(self.timings_ms[name], 3))
        self.current = None


@dataclass
class _Run:
    """What the stages of one run share: its settings and setup, its record, stage timer and
    report, what the stages got so far (``state``: for the pictures and for planning again)
    and how a real arm's motion is confirmed (see :func:`run_once`)."""

    config: RunConfig
    res: RunResources
    record: RunRecord
    timer: StageTimer
    report: dict[str, Any]
    state: dict[str, Any] = field(default_factory=dict)
    confirm: Callable[[str], bool] | None = None


def run_once(
    config: RunConfig,
    res: RunResources,
    record: RunRecord,
    *,
    confirm: Callable[[str], bool] | None = None,
    setup_ms: dict[str, float] | None = None,
) -> RunOutcome:
    """One pass through the stages (see the module docstring) into ``record``.

    ``confirm(prompt)`` asks the user before a real arm moves (None: no terminal to ask
    on, so a real arm is refused unless ``config.assume_yes``). Never raises: the outcome
    carries the error (``KeyboardInterrupt`` becomes ``interrupted``; any other exception, a
    bug, a runtime failure naming it, its traceback kept in the record's ``traceback.txt``),
    and the record is finished either way.
    """
    timer = StageTimer(record)
    report: dict[str, Any] = {
        "status": None,
        "task": res.task.name,
        "source": config.source,
        "mode": config.mode,
        "run_dir": str(record.folder),
    }
    run = _Run(config, res, record, timer, report, confirm=confirm)
    state = run.state
    error: BaseException | None = None
    arm = None
    physics = is_physical(config, res)
    if config.mode == "mock" and res.world is not None:
        report["world"] = config.sim.world
    try:
        if config.mode != "dry-run" and not physics:
            with timer.stage("connect", driver=res.driver_config.type):
                arm = stages.open_arm(config, res)
                record.event("connect", "arm", id=stages.check_arm(res, arm))
                q_start = np.asarray(arm.read_state().q, dtype=float)
        else:
            # the physics arm is built with its world, once the scene is made: at home
            q_start = np.asarray(res.robot.home_q, dtype=float)
        report["q_start_deg"] = np.round(np.degrees(q_start), 3).tolist()
        plan = _perceive_and_plan(run, q_start)
        if physics:
            arm = state["physical"].arm
        if config.mode == "dry-run":
            report["status"] = "ok"
        else:
            assert arm is not None
            with timer.stage("record"):
                # what led to the motion is on disk before it starts, and the disk takes
                # what the motion adds
                record.wait()
                space = stages.check_record_space(record, plan, pictures=config.pictures)
                record.event("record", "space", **space)
            _execute_and_check(run, arm, plan)
    except KeyboardInterrupt:
        error = Interrupted("interrupted; nothing further was sent to the arm")
    except YoeoError as exc:
        error = exc
    except Exception as exc:  # a bug: the record keeps what it had, and the traceback
        text = traceback.format_exc().encode("utf-8")
        trace = record.attempt(lambda: record.write_bytes(TRACEBACK_FILE, text, key="traceback"))
        where = f"traceback in {trace}" if trace else "its traceback could not be written"
        error = RuntimeFailure(
            f"internal error in stage {timer.current}: {type(exc).__name__}: {exc} ({where})"
        )
        report["internal_error"] = True
    finally:
        if arm is None and "physical" in state:
            arm = state["physical"].arm
        stages.close_arm(arm, record)
    return _finish(run, error, setup_ms)


def _perceive_and_plan(run: _Run, q_start: np.ndarray) -> TaskPlan:
    """The stages from the sim scene to the safety check: the plan that may be executed.
    What each stage got is kept in ``run.state`` (for the pictures) as soon as it has it."""
    config, res, record, timer = run.config, run.res, run.record, run.timer
    report, state = run.report, run.state
    sim_scene = None
    if res.world is not None:
        with timer.stage("scene"):
            sim_scene = stages.sim_scene(config, res, q_start)
    if is_physical(config, res):
        assert sim_scene is not None
        from yoeo_robot.run.physical import open_physical_run

        with timer.stage("connect", driver="physics"):
            physical = open_physical_run(res, sim_scene, q_start)
            state["physical"] = physical
            record.event("connect", "arm", id=stages.check_arm(res, physical.arm))

    with timer.stage("capture", source=config.source):
        arm = () if "physical" not in state else state["physical"].arm_meshes()
        capture = stages.capture_view(config, res, sim_scene, arm_meshes=arm)
        state["capture"] = capture
        stages.check_camera(capture, res)
        record.in_background(lambda: record_capture(record, capture))
        report["capture"] = capture.summary()
        if capture.truth is not None:
            truth = capture.truth.describe()
            record.in_background(
                lambda: record.write_json("sim_truth.json", truth, key="sim_truth")
            )

    with timer.stage("segment", method=config.segmentation.method):
        # the arm can be in a real camera's view and in the physics world's
        arm_in_view = config.mode == "real" or "physical" in state
        segmentation = stages.segment(config, capture, res, arm_q=q_start if arm_in_view else None)
        state["segmentation"] = segmentation
        record.in_background(lambda: record_segmentation(record, segmentation))
        report["segmentation"] = segmentation_summary(segmentation)

    with timer.stage("perceive", oracle=config.perception.oracle):
        seen = stages.perceive(config, capture, segmentation, res)
        state["view"], state["prediction"] = seen.view, seen.prediction
        parts = stages.locate_parts(config, res, capture, segmentation, seen)
        state["parts_cam"] = parts.camera
        record.in_background(
            lambda: record_predictions(
                record, seen.view, seen.prediction, parts.camera, parts.base, parts.refinements
            )
        )
        report["parts"] = parts_summary(parts.base, parts.refinements)
        report["perception_ms"] = dict(seen.prediction.stages_ms)

    with timer.stage("target"):
        candidates = target_candidates(
            res.task,
            parts.base,
            config.planning.max_targets,
            config.segmentation.workspace.centre,
            notes=parts.refinements or None,
        )
        box_for = None
        if config.planning.object_box:
            box_for = _collision_boxes(run, capture, segmentation, seen, parts.base)

    attempts: list[dict[str, Any]] = []
    # every candidate's refusal stays in the report, also when none can be planned on
    report["plan_attempts"] = attempts
    with timer.stage("plan", candidates=candidates):
        plan = stages.plan_target(
            res, parts.base, candidates, segmentation.table, box_for, q_start, attempts
        )
        # what planning on another candidate needs, after a grasp that closed on nothing
        state["replan"] = (parts.base, candidates, segmentation.table, box_for)
        state["plan"] = plan
        state["target"] = plan.target_index
        # written here, not on the writer thread: its CSV is Python that holds the GIL (no
        # overlap to gain), and a plan must not wait for a writer starved by other work
        record_plan(record, plan)
        report["target"] = target_summary(
            parts.base[plan.target_index], plan.target_index, plan, attempts
        )
        report["plan"] = plan_summary(plan)
        del report["plan_attempts"]  # the target's "alternatives" hold them

    with timer.stage("safety"):
        report["safety"] = stages.check_safety(plan, res.limits, q_start)
    return plan


def _collision_boxes(
    run: _Run,
    capture: Capture,
    segmentation: Segmentation,
    seen: stages.Perception,
    parts_base: list[PartEstimate],
) -> Callable[[int], ObjectBox]:
    """The object box to plan with for each target candidate (the target and its handle
    left out of the body); the last one made is the report's ``collision_box``."""
    from yoeo_robot.planning.policy import find_handle

    res, report = run.res, run.report

    def box_for(index: int) -> ObjectBox:
        touched = [parts_base[index]]
        handle = find_handle(res.task, parts_base, index)
        if handle is not None:
            touched.append(parts_base[handle])
        target = parts_base[index]
        box = collision_box(
            capture,
            segmentation,
            seen.view,
            seen.prediction.sem_label,
            res.base_T_camera,
            exclude=touched,
            front_of=target if target.class_name in PANEL_CLASSES else None,
        )
        report["collision_box"] = box.to_dict()
        return box

    return box_for


def _execute_and_check(run: _Run, arm: ArmDriver, plan: TaskPlan) -> None:
    """Confirm (a real arm), execute the plan on ``arm`` and, for a sim scene on the mock,
    check the result against the simulator's true articulation."""
    config, res, record, timer = run.config, run.res, run.record, run.timer
    report, state = run.report, run.state
    if config.mode == "real":
        with timer.stage("confirm"):
            _confirm(run, plan)
    runs: list[SegmentRun] = []
    state["runs"] = runs

    def first_command() -> None:
        timer.marks["first_command"] = time.perf_counter()
        record.event("execute", "first_command")

    capture = state["capture"]
    physical = state.get("physical")

    def follow(plan: TaskPlan) -> None:
        if physical is not None:
            from yoeo_robot.run.physical import aimed_part

            target = res.task.target_class
            physical.follow(aimed_part(target, capture.truth.placed, plan, res.robot.fk), target)

    follow(plan)
    with timer.stage("execute", segments=len(plan.segments)):
        from yoeo_robot.run.execute import EmptyGrasp, GraspCheck, OffCentreGrasp, execute_plan

        tried = [plan.target_index]
        recentred: dict[int, list[float]] = {}  # per part: the sides the hand was moved to
        gripper = res.task.gripper
        try:
            while True:
                grasp_check = None
                if config.execution.next_after_empty_grasp:
                    grasp_check = GraspCheck(
                        hold_fingers=gripper.hold_fingers,
                        recentre=gripper.recentre_m > 0
                        and len(recentred.get(plan.target_index, ())) < MAX_RECENTRES,
                    )
                try:
                    execute_plan(
                        arm,
                        plan,
                        runs,
                        close_mode=config.execution.close_mode,
                        # the first command of the run, not of a plan after an empty grasp
                        on_first_command=None if runs else first_command,
                        on_segment=None if physical is None else physical.on_segment,
                        grasp_check=grasp_check,
                    )
                    break
                except EmptyGrasp as empty:
                    plan = _next_after_empty_grasp(run, arm, plan, runs, tried, empty)
                except OffCentreGrasp as off:
                    sides = recentred.setdefault(plan.target_index, [])
                    sides.append(float(off.toward_y))
                    plan = _grasp_again(run, arm, plan, runs, off, sides)
                follow(plan)
        except BaseException as exc:
            if physical is not None:
                # what the world says of a stopped run is kept (over-torque, a stall ...)
                stopped = exc
                record.attempt(lambda: _judge_physical(run, runs, stopped))
            raise
        finally:
            report["execution"] = record_execution(record, runs, plan)
    report["status"] = "ok"
    if physical is not None:
        with timer.stage("check", world="physics"):
            check = _judge_physical(run, runs, None)
            if check.success is False:
                raise RuntimeFailure(f"physical check failed ({check.category}): {check.message}")
        return
    if capture.truth is not None and config.mode == "mock":
        with timer.stage("check"):
            from yoeo_robot.simcheck import check_in_sim

            check = check_in_sim(
                res.task.target_class,
                capture.truth.placed,
                [r.executed() for r in runs],
                res.robot.fk,
            )
            record.attempt(
                lambda: record.write_json("sim_check.json", check.to_dict(), key="sim_check")
            )
            report["sim_check"] = check.to_dict()
            if check.success is False:
                raise RuntimeFailure(f"simulated check failed: {check.message}")


def _next_after_empty_grasp(
    run: _Run, arm: ArmDriver, plan: TaskPlan, runs: list, tried: list[int], empty: BaseException
) -> TaskPlan:
    """After a grasp that closed on nothing: open the fingers, go back along the reach and
    the approach (:func:`~yoeo_robot.planning.planner.withdrawal`), and plan on the next
    candidate not tried yet, from where the arm stands; the plan to execute next. Each empty
    grasp is kept in ``report["empty_grasps"]``. Raises :class:`RuntimeFailure` (exit 1) when
    no candidate is left or none can be planned on (the arm back at the start)."""
    res = run.res
    entry: dict[str, Any] = {"target_index": plan.target_index, "message": str(empty)}
    run.report.setdefault("empty_grasps", []).append(entry)
    run.record.event("execute", "empty_grasp", target=plan.target_index)
    (parts, candidates, table, box_for), q_now = _withdraw(run, arm, plan, runs)
    left = [i for i in candidates if i not in tried]
    if not left:
        raise RuntimeFailure(
            f"the grasp on part {plan.target_index} closed on nothing ({empty}), and no other "
            f"{res.task.target_class} is left to try; the arm went back to its start"
        )
    attempts: list[dict[str, Any]] = []
    try:
        plan = stages.plan_target(res, parts, left, table, box_for, q_now, attempts)
    except SafetyRefusal as exc:
        raise RuntimeFailure(
            f"the grasp on part {plan.target_index} closed on nothing ({empty}), and no other "
            f"candidate could be planned on: {exc.one_line()}; the arm went back to its start"
        ) from None
    tried.append(plan.target_index)
    entry["then"] = plan.target_index
    return _take_plan(run, plan, parts, attempts, q_now)


def _withdraw(
    run: _Run, arm: ArmDriver, plan: TaskPlan, runs: list
) -> tuple[tuple[Any, ...], np.ndarray]:
    """Let go and go back along the plan's reach and approach; what planning again needs
    (``state["replan"]``: parts, candidates, table, box maker) and where the arm stands."""
    from yoeo_robot.planning.planner import withdrawal
    from yoeo_robot.run.execute import execute_plan

    physical = run.state.get("physical")
    on_segment = None if physical is None else physical.on_segment
    execute_plan(arm, plan, runs, segments=withdrawal(plan), on_segment=on_segment)
    return run.state["replan"], np.asarray(arm.joint_positions(), dtype=float)


def _take_plan(
    run: _Run,
    plan: TaskPlan,
    parts: list[PartEstimate],
    attempts: list[dict[str, Any]],
    q_now: np.ndarray,
) -> TaskPlan:
    """A new plan from where the arm stands: checked, recorded, confirmed on a real arm."""
    stages.check_safety(plan, run.res.limits, q_now)
    run.state["plan"] = plan
    run.state["target"] = plan.target_index
    record_plan(run.record, plan)
    index = plan.target_index
    run.report["target"] = target_summary(parts[index], index, plan, attempts)
    run.report["plan"] = plan_summary(plan)
    if run.config.mode == "real":
        _confirm(run, plan)
    return plan


MAX_RECENTRES = 2
"""Second grasps of one part after two-finger grasps (:func:`_grasp_again`)."""


def recentre_step(step_m: float, sides: list[float]) -> float:
    """How far the next grasp moves along the tool's y [m, signed], given the sides the
    part lay toward at each two-finger grasp of it (the last one now): ``step_m`` toward the
    last side, halved at every turn of side (a bisection: the first move overshot)."""
    turns = sum(1 for a, b in pairwise(sides) if a != b)
    return step_m * 0.5**turns * sides[-1]


def _grasp_again(
    run: _Run, arm: ArmDriver, plan: TaskPlan, runs: list, off: BaseException, sides: list[float]
) -> TaskPlan:
    """After a grasp that holds its part by two fingers of three: let go, go back, and plan
    the same part again with its estimate moved toward the side the fingers that stopped on
    it are (the tool's y at the grasp, ``off.toward_y``; :func:`recentre_step` of
    ``task.gripper.recentre_m``: half as far back when the last move overshot); the part as
    it was when that cannot be planned. Kept in ``report["recentred"]``; the moved estimate
    stays the one later plans use."""
    res = run.res
    index = plan.target_index
    shift = recentre_step(res.task.gripper.recentre_m, sides) * plan.grasp_pose[:3, 1]
    entry = {"target_index": index, "message": str(off), "shift_m": np.round(shift, 4).tolist()}
    run.report.setdefault("recentred", []).append(entry)
    run.record.event("execute", "recentre", target=index)
    (parts, candidates, table, box_for), q_now = _withdraw(run, arm, plan, runs)
    moved = list(parts)
    moved[index] = parts[index].transformed(make_T(t=shift), parts[index].frame)
    attempts: list[dict[str, Any]] = []
    try:
        again = stages.plan_target(res, moved, [index], table, box_for, q_now, attempts)
        chosen = moved
        run.state["replan"] = (moved, candidates, table, box_for)
    except SafetyRefusal:
        entry["shift_m"] = None  # the moved grasp could not be planned: the one as estimated
        again = stages.plan_target(res, parts, [index], table, box_for, q_now, attempts)
        chosen = parts
    return _take_plan(run, again, chosen, attempts, q_now)


def is_physical(config: RunConfig, res: RunResources) -> bool:
    """Whether this run's mock arm moves in the physics world."""
    return config.mode == "mock" and res.world is not None and config.sim.world == "physics"


def _as_kinematic(runs: list[SegmentRun]) -> list[ExecutedSegment]:
    """The executed segments as the kinematic check reads a mock's: a physical hand that
    closed on something counts as closed (its fingers stop on the part, short of the
    closure the mock reports)."""
    out = []
    for r in runs:
        seg = r.executed()
        if seg.closure is not None and r.gripper is not None and r.gripper.get("contact"):
            seg = replace(seg, closure=np.ones_like(seg.closure))
        out.append(seg)
    return out


def _judge_physical(run: _Run, runs: list[SegmentRun], error: BaseException | None):
    """The physics world's verdict (``sim_check``), the kinematic check of the same joint
    log beside it (``kinematic_check``), and the world's summary (``physics``)."""
    from yoeo_robot.simcheck import check_in_sim

    res, state = run.res, run.state
    placed = state["capture"].truth.placed
    target = res.task.target_class
    check = state["physical"].record_verdict(target, runs, error, run.record, run.report)
    kinematic = check_in_sim(target, placed, _as_kinematic(runs), res.robot.fk)
    run.report["kinematic_check"] = kinematic.to_dict()
    state["physics_check"] = check
    return check


def _finish(
    run: _Run, error: BaseException | None, setup_ms: dict[str, float] | None
) -> RunOutcome:
    """Complete the report (status, where it stopped, timings, latency), write
    ``result.json``, draw the pictures and write ``result.json`` again with them."""
    config, res, record, timer = run.config, run.res, run.record, run.timer
    report, state = run.report, run.state
    stopped_at = timer.current if error is not None else None
    error, stopped_at = settle_record(record, report, error, stopped_at)
    if error is not None:
        report["status"] = status_of(error)
        report["error"] = error.one_line() if isinstance(error, YoeoError) else str(error)
    report["stopped_at"] = stopped_at
    report["failure_category"] = None if error is None else stage_category(stopped_at)
    exit_code = 0 if error is None else int(getattr(error, "exit_code", 1))
    report["exit_code"] = exit_code
    report["timings_ms"] = {k: round(v, 3) for k, v in timer.timings_ms.items()}
    if setup_ms:
        report["setup_ms"] = {k: round(v, 3) for k, v in setup_ms.items()}
    if "first_command" in timer.marks:
        latency = timer.marks["first_command"] - timer.marks["capture_start"]
        latency -= timer.timings_ms.get("confirm", 0.0) / 1e3
        report["capture_to_first_command_ms"] = round(latency * 1e3, 3)
    unwritten = finish_record(record, report)
    if unwritten is None and state.get("capture") is not None:
        from yoeo_robot.run.pictures import write_run_pictures

        try:
            write_run_pictures(
                config,
                record,
                state,
                report,
                base_T_camera=res.base_T_camera,
                fk=res.robot.fk,
                task_name=res.task.name,
            )
        except (KeyboardInterrupt, Interrupted):  # a second Ctrl-C: the pictures can wait
            report["pictures_error"] = "interrupted"
            record.event("pictures", "error", error="interrupted")
        # the result already written stays when this one cannot be (its reserve is spent)
        finish_record(record, report)
    if unwritten is not None and error is None:
        error = unwritten
        report.update(status=status_of(error), error=error.one_line(), exit_code=error.exit_code)
        exit_code = error.exit_code
    warn_incomplete(record, unwritten, error)
    return RunOutcome(
        status=report["status"],
        exit_code=exit_code,
        stopped_at=stopped_at,
        error=error,
        report=report,
        run_dir=record.folder,
    )


def _confirm(run: _Run, plan: TaskPlan) -> None:
    """Ask before a real arm moves (``--yes`` says yes); refused when not confirmed."""
    config, res, report, confirm = run.config, run.res, run.report, run.confirm
    if config.assume_yes:
        report["confirmed"] = "--yes"
        return
    target = report.get("target", {})
    prompt = (
        f"Move the real arm ({res.driver_config.type}): task {res.task.name} on part "
        f"{target.get('index')} ({target.get('class_name')}), "
        f"{plan.summary.duration_s:.1f} s of motion"
        + "".join(f" ({note})" for note in plan.notes)
        + "?"
    )
    if confirm is None:
        raise SafetyRefusal(
            "the real arm moves only after confirmation, and there is no terminal to ask on; "
            "nothing moved",
            hint="run it in a terminal, or pass --yes",
        )
    if not confirm(prompt):
        raise SafetyRefusal("not confirmed; nothing moved")
    report["confirmed"] = "prompt"


def run_task(
    config: RunConfig,
    *,
    confirm: Callable[[str], bool] | None = None,
    resources: RunResources | None = None,
) -> RunOutcome:
    """Load the setup (unless given), make the run record (``result.json`` saying
    ``running``) and run once.

    A failure in the setup (unknown task, no calibration, a bad driver file ...) is found
    before the run starts: it writes no run record (the outcome's ``run_dir`` is None,
    ``stopped_at`` is ``setup``). A record that cannot be written at all (disk full,
    read-only) fails at once, exit 3, before anything connects.
    """
    report: dict[str, Any] = {
        "task": config.task,
        "source": config.source,
        "mode": config.mode,
        "run_dir": None,
    }
    if resources is None:
        start = time.perf_counter()
        try:
            resources = prepare(config)
        except (YoeoError, KeyboardInterrupt) as exc:
            error = exc if isinstance(exc, YoeoError) else Interrupted("interrupted during setup")
            return _before_the_run(report, error, time.perf_counter() - start)
    record: RunRecord | None = None
    try:
        record = RunRecord.create(config.runs_dir, config.task)
        report["run_dir"] = str(record.folder)
        record.write_yaml("config.yaml", config.model_dump(mode="json"), key="config")
        record.begin(report)
        record_setup(record, resources)
    except RecordError as exc:
        error = RecordError(
            f"{exc.message}; nothing ran, and the record holds no result", hint=exc.hint
        )
        outcome = _before_the_run(report, error, None)
        outcome.run_dir = None if record is None else record.folder
        return outcome
    except YoeoError as exc:  # the runs folder cannot be made
        return _before_the_run(report, exc, None)
    return run_once(config, resources, record, confirm=confirm, setup_ms=resources.setup_ms)


def record_setup(record: RunRecord, resources: RunResources) -> None:
    """Log the setup's timings and copy the calibration and the driver file used."""
    record.event("setup", "end", **{k: round(v, 3) for k, v in resources.setup_ms.items()})
    record.copy_file(resources.calibration_path, "calibration.yaml", key="calibration")
    if resources.driver_config.source is not None:
        record.copy_file(resources.driver_config.source, "driver.yaml", key="driver")


def _before_the_run(
    report: dict[str, Any], error: YoeoError, elapsed_s: float | None
) -> RunOutcome:
    """The outcome of a run that never started (no record, or one without a result)."""
    report.update(
        status=status_of(error),
        stopped_at="setup",
        failure_category="setup",
        error=error.one_line(),
        exit_code=error.exit_code,
    )
    if elapsed_s is not None:
        report["timings_ms"] = {"setup": round(elapsed_s * 1e3, 3)}
    return RunOutcome(report["status"], error.exit_code, "setup", error, report, None)
