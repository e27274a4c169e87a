"""``yoeo-robot replay RUN_DIR``: execute a recorded plan again, after re-checking it.

The plan is read from the run record: ``plan/plan.json`` (the segments) and
``plan/trajectory.npz``, the trajectory that is executed; ``plan/trajectory.csv`` holds the
same samples for reading and editing it changes nothing, so a record whose CSV disagrees
with its npz is refused (exit 3), as is a record with any damaged file (named). A record
cut short (its run was killed) is replayed when its plan is whole; what it holds and what
it misses is reported (``replayed_record``). Before anything moves the plan is checked
against the *current* state:

1. the connected arm is the one the recorded calibration was made with (``robot.id``);
2. the arm is where the plan starts (within the driver's start tolerance);
3. every move passes the current driver file's safety limits (which may be stricter than
   those of the original run), chained from the arm's measured position;
4. every move keeps clear of the recorded table plane and object box (the planner's
   collision check, run again with the current robot model);
5. the replay's own record has room for the joint logs.

Then, on a real arm, the user confirms (or ``--yes``), and the segments are executed like
``run`` does.

``replay RUN_DIR --mock-arm --world physics`` replays a simulated run's plan on the simulated
arm in the physics world of the record's own scene (:func:`physics_replay_world`; a
kinematic-world record in an exact physics world), judged as ``run --world physics`` judges
(``sim_check.json``, ``physics_timeline.csv``): did the plan survive contact?

The replay gets its own record, ``runs/<UTC>_<task>_replay/``, whose
``result.json`` names the run it replayed. A record that cannot be read at all gives a
report (``stopped_at: load``) and no replay record.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot.errors import InputError, Interrupted, RuntimeFailure, SafetyRefusal, YoeoError
from yoeo_robot.run.pipeline import RunOutcome, StageTimer
from yoeo_robot.run.report import (
    finish_record,
    record_execution,
    settle_record,
    stage_category,
    status_of,
    warn_incomplete,
)
from yoeo_robot.run.stages import check_record_space, close_arm
from yoeo_robot.runs import RecordError, RunInfo, RunRecord, inspect_run, load_run

__all__ = [
    "AUTHORITATIVE_TRAJECTORY",
    "check_replay",
    "check_trajectory_csv",
    "physics_replay_world",
    "replay_run",
]

AUTHORITATIVE_TRAJECTORY = "plan/trajectory.npz"
"""The file of a record that ``replay`` executes (``trajectory.csv`` is a copy to read)."""

_T_TOLERANCE_S = 6e-4  # the CSV writes times with 3 decimals
_RELATIVE_TOLERANCE = 1e-8  # ... and joint values with 9 significant digits


def check_replay(plan: Any, robot: Any, limits: Any, q_now: np.ndarray) -> dict[str, Any]:
    """Re-check a recorded plan against the arm's position ``q_now`` [rad], the driver's
    ``limits`` and the recorded obstacles; raises a :class:`SafetyRefusal` subclass."""
    from yoeo_robot.drivers.errors import StartStateRefusal
    from yoeo_robot.planning.collision import check_trajectory as check_collisions
    from yoeo_robot.run.execute import check_plan_safety

    q0 = np.asarray(plan.q_start, dtype=float)
    q_now = np.asarray(q_now, dtype=float)
    diff = np.abs(np.angle(np.exp(1j * (q_now - q0))))
    worst = int(np.argmax(diff))
    if diff[worst] > limits.start_tolerance_rad:
        raise StartStateRefusal(
            f"the arm is not where the recorded plan starts: joint {worst + 1} is "
            f"{np.degrees(diff[worst]):.1f} deg away (tolerance "
            f"{np.degrees(limits.start_tolerance_rad):.1f} deg); nothing moved",
            joint=worst,
            value=float(diff[worst]),
            limit=float(limits.start_tolerance_rad),
            hint="move the arm to the plan's start (q_start_deg in plan/plan.json) first",
        )
    report = check_plan_safety(plan, limits, q_now)
    clearance_table = np.inf
    clearance_box = np.inf
    clock = 0.0
    for seg in plan.segments:
        if seg.trajectory is None:
            continue
        result = check_collisions(
            robot,
            seg.trajectory,
            table=plan.table,
            object_box=plan.object_box,
            time_offset_s=clock,
        )
        clock += seg.trajectory.duration_s
        clearance_table = min(clearance_table, result.min_table_clearance_m)
        clearance_box = min(clearance_box, result.min_object_clearance_m)
    report["min_table_clearance_m"] = None if np.isinf(clearance_table) else clearance_table
    report["min_object_clearance_m"] = None if np.isinf(clearance_box) else clearance_box
    return report


def check_trajectory_csv(csv_path: Path, trajectory: Any) -> None:
    """``plan/trajectory.csv`` must hold the samples of ``trajectory`` (read from
    ``trajectory.npz``) to the precision it is written with: an :class:`InputError` naming
    the first sample and column that differ otherwise."""
    n = trajectory.n_joints
    columns = (
        ["t_s", "phase"]
        + [f"q{i + 1}_rad" for i in range(n)]
        + [f"qd{i + 1}_rad_s" for i in range(n)]
        + [f"qdd{i + 1}_rad_s2" for i in range(n)]
    )
    hint = (
        f"{AUTHORITATIVE_TRAJECTORY} is the trajectory replay executes and trajectory.csv a "
        "copy for reading (editing it changes nothing): restore the CSV, or delete it to "
        "replay the npz as recorded"
    )

    def refuse(what: str) -> InputError:
        return InputError(
            f"disagrees with trajectory.npz: {what}; nothing moved", path=csv_path, hint=hint
        )

    try:
        with csv_path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"damaged record file: {exc}", path=csv_path) from None
    if not rows or rows[0] != columns:
        raise refuse("its header is not the trajectory's columns")
    body = rows[1:]
    if len(body) != len(trajectory):
        raise refuse(f"{len(body)} rows, the npz has {len(trajectory)} samples")
    try:
        values = np.array([[float(v) for v in [r[0], *r[2:]]] for r in body], dtype=float)
    except (ValueError, IndexError):
        raise refuse("a row that is not a full row of numbers") from None
    if values.shape[1] != 1 + 3 * n:
        raise refuse("rows of the wrong length")
    phases = [r[1] for r in body]
    names = trajectory.phase_names
    expected_phases = (
        [names[k] for k in trajectory.phase] if trajectory.phase is not None else [""] * len(body)
    )
    recorded = np.column_stack([trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd])
    off = ~np.isclose(values, recorded, rtol=_RELATIVE_TOLERANCE, atol=1e-12)
    off[:, 0] = np.abs(values[:, 0] - recorded[:, 0]) > _T_TOLERANCE_S
    bad_phase = [k for k, (a, b) in enumerate(zip(phases, expected_phases, strict=True)) if a != b]
    rows_off = np.flatnonzero(off.any(axis=1))
    first = min([*rows_off.tolist(), *bad_phase[:1]], default=None)
    if first is None:
        return
    if first in bad_phase[:1] and not off[first].any():
        raise refuse(
            f"sample {first} (t = {recorded[first, 0]:.3f} s) is in phase {phases[first]!r} "
            f"here, {expected_phases[first]!r} in the npz"
        )
    column = int(np.flatnonzero(off[first])[0])
    name = columns[0] if column == 0 else columns[column + 1]
    raise refuse(
        f"sample {first} (t = {recorded[first, 0]:.3f} s), column {name}: "
        f"{values[first, column]:.9g} here, {recorded[first, column]:.9g} in the npz"
    )


def _load_plan(run: RunInfo) -> tuple[Any, dict[str, Any]]:
    """The recorded plan, its trajectory from ``trajectory.npz``, checked against the CSV;
    :class:`InputError` naming the file that is missing, damaged or disagrees."""
    from yoeo_robot.planning.planner import TaskPlan
    from yoeo_robot.trajectory import JointTrajectory

    assert run.plan_dir is not None
    npz = run.plan_dir / "trajectory.npz"
    try:
        plan = TaskPlan.load(run.plan_dir)
        trajectory = JointTrajectory.load_npz(npz)
    except InputError:
        raise
    except Exception as exc:  # a plan.json with keys missing or of the wrong type
        raise InputError(
            f"damaged record file, cannot read the plan: {type(exc).__name__}: {exc}",
            path=run.plan_dir / "plan.json",
        ) from None
    csv_path = run.plan_dir / "trajectory.csv"
    source = {"trajectory": AUTHORITATIVE_TRAJECTORY, "csv": "missing"}
    if csv_path.is_file():
        check_trajectory_csv(csv_path, trajectory)
        source["csv"] = "matches"
    return plan, source


def _check_record(run: RunInfo) -> None:
    """A record with a damaged file, or without a plan, is not replayed (exit 3)."""
    contents = run.contents
    if contents.damaged:
        name, why = next(iter(contents.damaged.items()))
        others = len(contents.damaged) - 1
        raise InputError(
            f"damaged record file ({why})"
            + (f", and {others} other damaged file{'s' if others > 1 else ''}" if others else "")
            + "; nothing moved",
            path=run.folder / name,
        )
    if run.plan_dir is None:
        where = run.result.get("stopped_at")
        if where:
            text = f"the run stopped at {where}, before a plan was made: nothing to replay"
        else:
            text = f"no plan to replay: {contents.describe()}"
        raise InputError(text, path=run.folder)


def _calibration_file(run: RunInfo) -> Path:
    """The record's calibration copy: its own, or, for one trial of a batch, the batch's
    (``--trials`` keeps one copy in the batch folder)."""
    own = run.folder / "calibration.yaml"
    batch = run.folder.parent
    if not own.is_file() and (batch / "trials.json").is_file():
        shared = batch / "calibration.yaml"
        if shared.is_file():
            return shared
    return own


def _recorded_calibration(run: RunInfo) -> Any:
    from yoeo_robot.calibration.result import load_calibration

    path = _calibration_file(run)
    if not path.is_file():
        raise InputError(
            "missing from the record: the arm its plan was made for is unknown; nothing moved",
            path=path,
        )
    return load_calibration(path)


def _unreadable(run_dir: str | Path, error: InputError) -> RunOutcome:
    """The outcome of a record that cannot be read: a report, no replay record."""
    folder = Path(run_dir)
    contents = inspect_run(folder).to_dict() if folder.is_dir() else None
    report = {
        "status": status_of(error),
        "task": None,
        "replay_of": str(folder),
        "run_dir": None,
        "replayed_record": contents,
        "stopped_at": "load",
        "failure_category": "setup",
        "error": error.one_line(),
        "exit_code": error.exit_code,
    }
    return RunOutcome(report["status"], error.exit_code, "load", error, report, None)


class _Done(Exception):
    """Internal: the physics replay finished (its own path through :func:`replay_run`)."""


def physics_replay_world(run: RunInfo, plan: Any) -> tuple[Any, Any]:
    """The resources and the scene of a simulated run's record, rebuilt for the physics
    world: the record's config (task, sim source and seed, workspace, lab errors) and its
    calibration. A record of the kinematic world is replayed in an exact physics world (no
    lab errors: the world the run saw, with contact); the rebuilt scene must be the
    record's (same object, same place), else :class:`InputError` (exit 3) names the
    difference."""
    from yoeo_robot.run.config import RunConfig
    from yoeo_robot.run.resources import prepare
    from yoeo_robot.run.stages import sim_scene
    from yoeo_robot.sim.lab import LabErrorSpec

    truth_path = run.folder / "sim_truth.json"
    if not truth_path.exists():
        raise InputError(
            "only a simulated run can be replayed in the physics world: the record has no "
            "sim_truth.json",
            path=truth_path,
        )
    truth = json.loads(truth_path.read_text())
    data = dict(run.config)
    data["calibration"] = str(_calibration_file(run))
    data["pictures"] = False
    data["rerun"] = None
    config = RunConfig.model_validate(data)
    kinematic = config.sim.world != "physics"
    config.sim.world = "physics"
    if kinematic:
        config.sim.lab = LabErrorSpec.zero()
    config.perception.oracle = True  # the plan is recorded: no network is needed
    res = prepare(config)
    scene = sim_scene(config, res, np.asarray(plan.q_start, dtype=float))
    recorded = np.asarray(truth.get("base_T_object"), dtype=float)
    rebuilt = np.asarray(scene.placed.base_T_object, dtype=float)
    same = (
        scene.placed.category == truth.get("category")
        and recorded.shape == (4, 4)
        and float(np.abs(recorded - rebuilt).max()) < 1e-5
    )
    if not same:
        raise InputError(
            f"this version rebuilds another scene for {config.source} "
            f"({scene.placed.category} vs the record's {truth.get('category')}): the record "
            "cannot be replayed in the physics world",
            path=truth_path,
            key="category",
        )
    return res, scene


def replay_run(
    run_dir: str | Path,
    *,
    driver: str | None,
    real_time: bool = False,
    assume_yes: bool = False,
    runs_dir: str | Path = "runs",
    confirm: Callable[[str], bool] | None = None,
    world: str | None = None,
) -> RunOutcome:
    """Replay the plan recorded in ``run_dir`` on the arm ``driver`` (a driver file or name;
    ``mock`` for the simulated arm). ``world="physics"``: on the simulated arm in the
    physics world of the record's own scene (:func:`physics_replay_world`), judged by it.
    Never raises a project error: the outcome carries it.
    """
    try:
        run = load_run(run_dir)
    except InputError as exc:
        return _unreadable(run_dir, exc)
    task = str(run.result.get("task") or run.config.get("task") or "task")
    record = RunRecord.create(runs_dir, task, suffix="_replay")
    report: dict[str, Any] = {
        "status": None,
        "task": task,
        "replay_of": str(Path(run_dir)),
        "run_dir": str(record.folder),
        "replayed_record": run.contents.to_dict(),
    }
    try:
        record.begin({k: report[k] for k in ("task", "replay_of", "run_dir")}, kind="replay")
    except RecordError as exc:
        error = RecordError(f"{exc.message}; nothing ran", hint=exc.hint)
        report.update(
            status=status_of(error),
            stopped_at="setup",
            failure_category="setup",
            error=error.one_line(),
            exit_code=error.exit_code,
        )
        return RunOutcome(report["status"], error.exit_code, "setup", error, report, record.folder)
    stages = StageTimer(record)
    error: BaseException | None = None
    arm = None
    physical = None
    try:
        if world == "physics":
            if driver != "mock":
                raise InputError(
                    "the physics world moves the simulated arm only",
                    key="world",
                    hint="replay with --mock-arm --world physics",
                )
            with stages.stage("setup", world="physics"):
                _check_record(run)
                plan, report["plan_source"] = _load_plan(run)
                res, scene = physics_replay_world(run, plan)
                report["mode"] = "mock"
                report["driver"] = "physics"
                report["world"] = "physics"
                record.copy_file(run.plan_dir / "plan.json", "plan/plan.json", key="plan")
            with stages.stage("connect", driver="physics"):
                from yoeo_robot.run.physical import open_physical_run

                physical = open_physical_run(res, scene, plan.q_start)
                arm = physical.arm
                record.event("connect", "arm", id="physics")
                q_now = np.asarray(arm.read_state().q, dtype=float)
                report["q_now_deg"] = np.round(np.degrees(q_now), 3).tolist()
            with stages.stage("safety"):
                report["safety"] = check_replay(plan, res.robot, res.limits, q_now)
            runs: list[Any] = []
            with stages.stage("execute", segments=len(plan.segments)):
                from yoeo_robot.run.execute import execute_plan
                from yoeo_robot.run.physical import aimed_part

                target_class = res.task.target_class
                physical.follow(
                    aimed_part(target_class, scene.placed, plan, res.robot.fk), target_class
                )
                failure: BaseException | None = None
                try:
                    execute_plan(arm, plan, runs, on_segment=physical.on_segment)
                except YoeoError as exc:
                    failure = exc
                    raise
                finally:
                    report["execution"] = record_execution(record, runs, plan)
                    physical.record_verdict(target_class, runs, failure, record, report)
            report["status"] = "ok"
            if report["sim_check"].get("success") is False:
                check = report["sim_check"]
                raise RuntimeFailure(
                    f"physical check failed ({check.get('category')}): {check.get('message')}"
                )
            raise _Done()  # the rest of this function is the other arms' path
        with stages.stage("setup"):
            _check_record(run)
            plan, report["plan_source"] = _load_plan(run)
            calibration = _recorded_calibration(run)
            from yoeo_robot.run.config import RunConfig
            from yoeo_robot.run.resources import driver_config_for

            config = RunConfig(task=task, driver=driver)
            config.sim.real_time = real_time
            driver_config = driver_config_for(config)
            from yoeo_robot.drivers.safety import SafetyLimits
            from yoeo_robot.planning.robot import load_robot

            robot = load_robot(driver_config.robot)
            if robot.name != plan.robot:
                raise InputError(
                    f"the plan is for a {plan.robot}, the driver drives a {robot.name}",
                    path=run.plan_dir / "plan.json",
                    key="robot",
                )
            limits = SafetyLimits.from_config(driver_config.safety, robot.fk)
            report["mode"] = "mock" if driver_config.type == "mock" else "real"
            report["driver"] = driver_config.type
            record.copy_file(run.plan_dir / "plan.json", "plan/plan.json", key="plan")
            if driver_config.source is not None:
                record.copy_file(driver_config.source, "driver.yaml", key="driver")
        with stages.stage("connect", driver=driver_config.type):
            from yoeo_robot.calibration.result import arm_id, check_arm_id
            from yoeo_robot.drivers.factory import open_driver

            arm = open_driver(driver_config, fk=robot.fk, home_q=robot.home_q)
            arm.connect()
            connected = arm_id(arm)
            record.event("connect", "arm", id=connected)
            check_arm_id(
                calibration,
                connected,
                hint="replay a record on the arm its run was made with",
            )
            q_now = np.asarray(arm.read_state().q, dtype=float)
            report["q_now_deg"] = np.round(np.degrees(q_now), 3).tolist()
        with stages.stage("safety"):
            report["safety"] = check_replay(plan, robot, limits, q_now)
        with stages.stage("record"):
            space = check_record_space(record, plan, pictures=False)
            record.event("record", "space", **space)
        if driver_config.type != "mock":
            with stages.stage("confirm"):
                if assume_yes:
                    report["confirmed"] = "--yes"
                elif confirm is None:
                    raise SafetyRefusal(
                        "the real arm moves only after confirmation, and there is no terminal "
                        "to ask on; nothing moved",
                        hint="run it in a terminal, or pass --yes",
                    )
                elif not confirm(
                    f"Replay {task} from {run.folder} on the real arm "
                    f"({plan.summary.duration_s:.1f} s of motion)?"
                ):
                    raise SafetyRefusal("not confirmed; nothing moved")
                else:
                    report["confirmed"] = "prompt"
        runs: list[Any] = []
        with stages.stage("execute", segments=len(plan.segments)):
            from yoeo_robot.run.execute import execute_plan

            try:
                execute_plan(arm, plan, runs)
            finally:
                report["execution"] = record_execution(record, runs, plan)
        report["status"] = "ok"
    except _Done:
        pass
    except KeyboardInterrupt:
        error = Interrupted("interrupted; nothing further was sent to the arm")
    except YoeoError as exc:
        error = exc
    finally:
        close_arm(arm, record)
    stopped_at = stages.current if error is not None else None
    error, stopped_at = settle_record(record, report, error, stopped_at)
    exit_code = 0 if error is None else int(getattr(error, "exit_code", 1))
    if error is not None:
        report["status"] = status_of(error)
        report["error"] = error.one_line() if isinstance(error, YoeoError) else str(error)
    report.update(
        stopped_at=stopped_at,
        failure_category=None if error is None else stage_category(stopped_at),
        exit_code=exit_code,
        timings_ms={k: round(v, 3) for k, v in stages.timings_ms.items()},
        finished_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    )
    unwritten = finish_record(record, report)
    if unwritten is not None and error is None:
        error = unwritten
        exit_code = error.exit_code
        report.update(status=status_of(error), error=error.one_line(), exit_code=exit_code)
    warn_incomplete(record, unwritten, error)
    return RunOutcome(report["status"], exit_code, stopped_at, error, report, record.folder)
