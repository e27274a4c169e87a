"""What a run writes about itself: the run record's stage files and the entries of
``result.json``, and how an outcome is named (status, failure category).

Shared by ``run`` (:mod:`~yoeo_robot.run.pipeline`) and ``replay``
(:mod:`~yoeo_robot.run.replay`), so both records read the same way. Each ``record_*``
function writes its files at once (atomically, through the
:class:`~yoeo_robot.runs.RunRecord`); the pipeline runs the ones before the motion on the
record's writer thread.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from yoeo_robot.console import console
from yoeo_robot.errors import Interrupted, RuntimeFailure, SafetyRefusal, YoeoError
from yoeo_robot.runs import RecordError

if TYPE_CHECKING:
    from yoeo_robot.capture.base import Capture
    from yoeo_robot.partfit.protocol import Refinement
    from yoeo_robot.parts import PartEstimate
    from yoeo_robot.perception.estimator import Prediction
    from yoeo_robot.planning.planner import TaskPlan
    from yoeo_robot.run.execute import SegmentRun
    from yoeo_robot.runs import RunRecord
    from yoeo_robot.segmentation.base import Segmentation

__all__ = [
    "LOG_BYTES_PER_CYCLE",
    "PICTURE_BYTES",
    "TRACEBACK_FILE",
    "bytes_after_motion",
    "despite_interrupts",
    "finish_record",
    "parts_summary",
    "plan_summary",
    "record_capture",
    "record_execution",
    "record_plan",
    "record_predictions",
    "record_segmentation",
    "segmentation_summary",
    "settle_record",
    "stage_category",
    "status_of",
    "target_summary",
    "warn_incomplete",
]

TRACEBACK_FILE = "traceback.txt"
"""Where a run that hit an internal error (a bug) keeps its traceback."""

LOG_BYTES_PER_CYCLE = 1000
"""Joint log bytes per control cycle written after a move (measured: 650, .npz 240 and
.csv 410, for the 10 ms cycle of the mock and the USB arm)."""
PICTURE_BYTES = 2_000_000
"""What ``scene.png`` may take (measured: 0.53 MB)."""
_SUMMARY_BYTES = 256 * 1024  # execution.json, sim_check.json, events (result.json: reserved)
_CYCLE_S = 0.01  # the shortest control cycle: the most log rows per second
_SETTLE_CYCLES = 100  # per move: the settle time after its last sample, and a margin

_CATEGORY = {
    "capture": "perception",
    "segment": "perception",
    "perceive": "perception",
    "target": "perception",
    "plan": "planning",
    "safety": "planning",
    "record": "setup",
    "confirm": "execution",
    "connect": "execution",
    "scene": "setup",
    "execute": "execution",
    "check": "check",
}


def stage_category(stage: str | None) -> str:
    """The failure category of a stage: ``perception``, ``planning``, ``execution``, ``check``
    or ``setup``."""
    return _CATEGORY.get(stage or "", "setup")


def status_of(exc: BaseException) -> str:
    """``interrupted``, ``refused`` (a safety refusal: nothing moved) or ``failed``."""
    if isinstance(exc, Interrupted):
        return "interrupted"
    if isinstance(exc, SafetyRefusal):
        return "refused"
    return "failed"


def record_capture(record: RunRecord, capture: Capture) -> None:
    """Write the captured cloud as ``input.npz`` (with the source's labels, if it has them)."""
    from yoeo_robot.scene import Scene, write_scene

    scene = capture.scene
    if scene is None:
        scene = Scene.empty_parts(
            capture.points,
            colors=capture.colors,
            intrinsics=None
            if capture.intrinsics is None
            else capture.intrinsics.astype(np.float32),
            meta={"source": capture.source},
        )
    record.write_with("input.npz", lambda tmp: write_scene(tmp, scene), key="input")


def record_segmentation(record: RunRecord, segmentation: Segmentation) -> None:
    """Write ``segmentation.json`` and ``segmentation.npz`` (per-point labels)."""
    record.write_json("segmentation.json", segmentation.to_dict(), key="segmentation")
    record.write_npz(
        "segmentation.npz",
        labels=segmentation.labels.astype(np.int16),
        object_index=segmentation.object_index.astype(np.int32),
    )


def segmentation_summary(segmentation: Segmentation) -> dict[str, Any]:
    """The report's ``segmentation`` entry (box extents [m], base frame)."""
    return {
        "object_points": len(segmentation.object_index),
        "table_height_m": float(segmentation.table.height_m),
        "object_box_extents_m": np.round(segmentation.object_box.extents, 4).tolist(),
        "clusters": len(segmentation.clusters),
    }


def record_predictions(
    record: RunRecord,
    view: np.ndarray,
    prediction: Prediction,
    parts_cam: Sequence[PartEstimate],
    parts_base: Sequence[PartEstimate],
    refinements: Sequence[Refinement],
) -> None:
    """Write ``predictions.json`` (the parts in both frames, the refinements) and
    ``predictions.npz`` (the points shown to the network and its per-point labels)."""
    record.write_json(
        "predictions.json",
        {
            **prediction.to_dict(),
            "parts": [p.to_dict() for p in parts_cam],
            "parts_base": [p.to_dict() for p in parts_base],
            "refinement": [r.to_dict() for r in refinements],
            "view_points": len(view),
        },
        key="predictions",
    )
    record.write_npz(
        "predictions.npz",
        view_index=np.asarray(view, np.int32),
        sem_label=np.asarray(prediction.sem_label, np.int16),
        sem_score=np.asarray(prediction.sem_score, np.float32),
    )


def record_plan(record: RunRecord, plan: TaskPlan) -> None:
    """Write ``plan/``: ``trajectory.npz`` (what ``replay`` executes), ``trajectory.csv``
    (the same samples, for reading) and, last, ``plan.json`` (a plan folder with a
    ``plan.json`` is complete)."""
    order = ("trajectory.npz", "trajectory.csv", "plan.json")
    folder = record.write_folder("plan", plan.save, order)
    record.note_file("plan", folder / "plan.json")


def bytes_after_motion(plan: TaskPlan, *, pictures: bool) -> int:
    """What the record still writes once the arm has moved [bytes], at most: the joint
    logs of every move, the summaries and (``pictures``) ``scene.png``."""
    cycles = sum(
        seg.trajectory.duration_s / _CYCLE_S + _SETTLE_CYCLES
        for seg in plan.segments
        if seg.trajectory is not None
    )
    return int(cycles * LOG_BYTES_PER_CYCLE + _SUMMARY_BYTES + (PICTURE_BYTES if pictures else 0))


def parts_summary(
    parts_base: Sequence[PartEstimate], refinements: Sequence[Refinement]
) -> list[dict[str, Any]]:
    """The report's ``parts`` entry: each part in the base frame [m] and what found it."""
    return [
        {
            "index": i,
            "class_name": p.class_name,
            "score": round(float(p.score), 4),
            "position_m": np.round(np.asarray(p.t, float), 4).tolist(),
            "extents_m": np.round(np.asarray(p.extents, float), 4).tolist(),
            "found_by": refinements[i].found_by if refinements else "network",
        }
        for i, p in enumerate(parts_base)
    ]


def target_summary(
    part_base: PartEstimate, index: int, plan: TaskPlan | None, attempts: list[dict[str, Any]]
) -> dict[str, Any]:
    """The report's ``target`` entry: the part planned on (base frame), its joint, the grasp,
    and every candidate tried (``alternatives``)."""
    p = part_base if part_base.joint_axis is not None else part_base.with_prior_joint()
    return {
        "index": index,
        "class_name": part_base.class_name,
        "score": float(part_base.score),
        "frame": "base",
        "position_m": np.round(np.asarray(part_base.t, float), 5).tolist(),
        "base_T_part": np.round(part_base.pose, 6).tolist(),
        "extents_m": np.round(np.asarray(part_base.extents, float), 5).tolist(),
        "joint_type": ("fixed", "revolute", "prismatic")[int(p.joint_type)],
        "joint_axis": None if p.joint_axis is None else np.round(p.joint_axis, 6).tolist(),
        "joint_origin_m": None if p.joint_origin is None else np.round(p.joint_origin, 5).tolist(),
        "handle_index": None if plan is None else plan.handle_index,
        "grasp_pose": None if plan is None else np.round(plan.grasp_pose, 6).tolist(),
        "alternatives": attempts,
    }


def plan_summary(plan: TaskPlan) -> dict[str, Any]:
    """The report's ``plan`` entry: duration [s], clearances [m], peak speeds, segments."""
    s = plan.summary
    return {
        "duration_s": float(s.duration_s),
        "min_table_clearance_m": float(s.min_table_clearance_m),
        "min_object_clearance_m": None
        if not np.isfinite(s.min_object_clearance_m)
        else float(s.min_object_clearance_m),
        "peak_joint_speed_ratio": float(s.peak_joint_speed_ratio),
        "peak_contact_tool_speed_mps": float(s.peak_contact_tool_speed_mps),
        "samples": int(s.samples),
        "target_index": int(plan.target_index),
        "handle_index": plan.handle_index,
        "segments": [
            {"name": seg.name, "kind": seg.kind, "duration_s": round(seg.duration_s, 3)}
            for seg in plan.segments
        ],
        "notes": list(plan.notes),
    }


def record_execution(record: RunRecord, runs: list[SegmentRun], plan: TaskPlan) -> dict[str, Any]:
    """Write each executed move's joint log (``execution/<i>_<name>.npz`` and ``.csv``) and
    ``execution.json``; return the report's ``execution`` entry (segments, completed).

    Never raises for a file it cannot write (it runs after the arm moved, and must not hide
    how the motion ended): the failures go to the record's ``errors``."""
    for run in runs:
        if run.log is None:
            continue
        stem = f"execution/{run.index:02d}_{run.name}"
        key = f"execution_{run.index:02d}_{run.name}"  # the .npz is the one listed
        record.attempt(
            lambda log=run.log, s=stem, k=key: record.write_with(s + ".csv", log.to_csv, key=k)
        )
        record.attempt(
            lambda log=run.log, s=stem, k=key: record.write_with(s + ".npz", log.save_npz, key=k)
        )
    record.attempt(
        lambda: record.write_json("execution.json", [r.summary() for r in runs], key="execution")
    )
    # the plan's segments are the last ones run (after any empty grasp and its withdrawal)
    last = runs[-len(plan.segments) :]
    return {
        "segments": [r.summary() for r in runs],
        "completed": [r.name for r in last] == [s.name for s in plan.segments]
        and all(r.status == "completed" for r in last),
    }


_T = TypeVar("_T")


def despite_interrupts(action: Callable[[], _T]) -> _T:
    """``action()``, done again when a Ctrl-C (a second one: the run is already ending)
    cuts it short: for the writes that finish a record, each of them atomic."""
    for _ in range(3):
        try:
            return action()
        except (KeyboardInterrupt, Interrupted):
            continue
    return action()


def settle_record(
    record: RunRecord,
    report: dict[str, Any],
    error: BaseException | None,
    stopped_at: str | None,
) -> tuple[BaseException | None, str | None]:
    """Wait for the record's queued writes. A run that went well but whose record could not
    be written whole fails at ``record`` (exit 3; after a motion the message says that the
    task ran to its end); a run that failed keeps its own error."""
    try:
        despite_interrupts(record.wait)
    except YoeoError as exc:
        if error is None:
            return exc, "record"
    except Exception as exc:  # a bug in a writer
        if error is None:
            failure = RuntimeFailure(
                f"internal error while writing the run record: {type(exc).__name__}: {exc}"
            )
            return failure, "record"
    if error is None and record.errors:
        done = "the task ran to its end, but " if "execution" in report else ""
        n = len(record.errors)
        return (
            RecordError(
                f"{done}the run record is incomplete: {n} write{'s' if n > 1 else ''} failed, "
                f"the first: {record.errors[0]}",
                hint="make room on the disk of --runs-dir; the files that were written are "
                "listed in result.json",
            ),
            "record",
        )
    return error, stopped_at


def finish_record(record: RunRecord, report: dict[str, Any]) -> RecordError | None:
    """Write ``result.json``; the error when it cannot be written."""
    try:
        despite_interrupts(lambda: record.finish(report))
    except RecordError as exc:
        return RecordError(f"{exc.message}; result.json could not be written", hint=exc.hint)
    return None


def warn_incomplete(
    record: RunRecord, unwritten: RecordError | None, error: BaseException | None
) -> None:
    """Say on stderr that the record is incomplete, when the run's own error does not."""
    if unwritten is not None and error is not unwritten:
        console.print(f"[yellow]warning:[/yellow] {unwritten.one_line()}", soft_wrap=True)
    elif record.errors and error is not None and not isinstance(error, RecordError):
        console.print(
            f"[yellow]warning:[/yellow] the run record is incomplete: {len(record.errors)} "
            f"writes failed, the first: {record.errors[0]}",
            soft_wrap=True,
        )
