"""``yoeo-robot run --trials N --seed S``: N simulated runs (scenes ``sim:S`` .. ``sim:S+N-1``).

The setup (task, calibration, model, robot) is loaded once; each trial gets a fresh mock
arm and its own run record inside the batch folder ``runs/<UTC>_<task>_trials/``, whose
``trials.json`` holds the summary: successes, the success rate, the unchecked trials, the
failures by stage category (perception, planning, execution, check) with their messages,
and the capture-to-first-command latency with the time of each stage (median and 90th
percentile).

Each trial ends one of three ways (its ``outcome``):

- ``succeeded``: it ran to its end and the simulator's check of the part's motion passed;
- ``unchecked``: it ran to its end, but nothing checked that the task was done (a dry run
  executes nothing; a target class without a simulated check): never counted a success;
- ``failed``: a stage failed (the check among them).

In the physics world (``--world physics``) the check is the physical one; the summary then
also counts the physical failures by kind (``physical_failures``: missed_grasp, slipped,
collided, stalled, over_torque, not_executed) and lists the trials where the kinematic check
of the same joint log says otherwise (``checks_disagree``).

A batch *passes* when its success rate reaches ``min_success`` (1.0 unless given: every
trial succeeded); ``yoeo-robot run --trials`` exits 1 when it does not.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from typing import Any

import numpy as np

from yoeo_robot.errors import RuntimeFailure, UsageError
from yoeo_robot.run.config import RunConfig
from yoeo_robot.run.pipeline import LATENCY_STAGES, record_setup, run_once
from yoeo_robot.run.report import status_of
from yoeo_robot.run.resources import prepare
from yoeo_robot.runs import RunRecord

__all__ = [
    "FAILURE_CATEGORIES",
    "OUTCOMES",
    "batch_error",
    "run_trials",
    "summarize_trials",
    "trial_outcome",
]

FAILURE_CATEGORIES = ("perception", "planning", "execution", "check")
OUTCOMES = ("succeeded", "unchecked", "failed")


def trial_outcome(report: dict[str, Any]) -> tuple[str, str | None]:
    """``(outcome, why)`` of one trial's report (see the module docstring); ``why`` says
    why an ``unchecked`` trial was not checked (None for the others)."""
    if report.get("status") != "ok":
        return "failed", None
    check = report.get("sim_check")
    if check is not None and check.get("success") is True:
        return "succeeded", None
    if report.get("mode") == "dry-run":
        return "unchecked", "dry run: nothing was executed or checked"
    if check is None:
        return "unchecked", "no simulated check was made"
    return "unchecked", str(check.get("message") or "the simulated check gave no verdict")


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {
        "median": round(float(statistics.median(values)), 3),
        "p90": round(float(np.percentile(values, 90)), 3),
        "min": round(float(min(values)), 3),
        "max": round(float(max(values)), 3),
        "n": len(values),
    }


def summarize_trials(
    reports: list[dict[str, Any]], min_success: float | None = None
) -> dict[str, Any]:
    """The batch summary of trial reports (see the module docstring); ``min_success``: the
    success rate the batch must reach to pass (None: every trial)."""
    outcomes = [trial_outcome(r) for r in reports]
    successes = sum(1 for outcome, _ in outcomes if outcome == "succeeded")
    unchecked_why: dict[str, int] = {}
    for outcome, why in outcomes:
        if outcome == "unchecked":
            unchecked_why[str(why)] = unchecked_why.get(str(why), 0) + 1
    by_stage = dict.fromkeys(FAILURE_CATEGORIES, 0)
    failures = []
    for r, (outcome, _) in zip(reports, outcomes, strict=True):
        if outcome != "failed":
            continue
        category = r.get("failure_category") or "setup"
        by_stage[category] = by_stage.get(category, 0) + 1
        failures.append(
            {
                "source": r.get("source"),
                "stage": r.get("stopped_at"),
                "category": category,
                "error": r.get("error"),
                "run_dir": r.get("run_dir"),
            }
        )
    physical: dict[str, int] = {}
    disagree = []
    for r in reports:
        check, kinematic = r.get("sim_check") or {}, r.get("kinematic_check")
        if check.get("world") != "physics":
            continue
        if check.get("success") is False:
            kind = str(check.get("category"))
            physical[kind] = physical.get(kind, 0) + 1
        if kinematic is not None and kinematic.get("success") != check.get("success"):
            disagree.append(
                {
                    "source": r.get("source"),
                    "physics": {k: check.get(k) for k in ("success", "category", "message")},
                    "kinematic": {k: kinematic.get(k) for k in ("success", "message")},
                }
            )
    latency = [
        r["capture_to_first_command_ms"] for r in reports if "capture_to_first_command_ms" in r
    ]
    stage_ms = {
        name: _stats([r["timings_ms"][name] for r in reports if name in r.get("timings_ms", {})])
        for name in LATENCY_STAGES
    }
    network = [
        r["perception_ms"].get("network")
        for r in reports
        if isinstance(r.get("perception_ms"), dict) and "network" in r["perception_ms"]
    ]
    n = len(reports)
    rate = successes / n if n else 0.0
    required = 1.0 if min_success is None else float(min_success)
    return {
        "trials": n,
        "successes": successes,
        "success_rate": rate,
        "unchecked": sum(unchecked_why.values()),
        "unchecked_reasons": unchecked_why,
        "failed": len(failures),
        "min_success": min_success,
        "passed": n > 0 and successes >= required * n - 1e-9,
        "failures_by_stage": by_stage,
        "failures": failures,
        **(
            {"physical_failures": physical, "checks_disagree": disagree}
            if any((r.get("sim_check") or {}).get("world") == "physics" for r in reports)
            else {}
        ),
        "capture_to_first_command_ms": _stats(latency),
        "stage_ms": stage_ms,
        "network_ms": _stats([v for v in network if v is not None]),
    }


def run_trials(
    config: RunConfig,
    trials: int,
    seed: int,
    *,
    min_success: float | None = None,
    on_trial: Callable[[int, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run ``trials`` simulated trials from scene ``seed`` on; returns the batch summary
    (its ``passed``: whether the success rate reached ``min_success``, every trial when
    None).

    Raises the setup's error (no calibration, unknown task ...) before any trial runs and
    before any record is made. ``on_trial(i, report)`` is called after each trial
    (progress output).
    """
    if min_success is not None and not 0.0 <= min_success <= 1.0:
        raise UsageError(f"min_success must lie in [0, 1], got {min_success}")
    resources = prepare(config)
    batch = RunRecord.create(config.runs_dir, config.task, suffix="_trials")
    batch.write_yaml("config.yaml", config.model_dump(mode="json"), key="config")
    batch.begin({"task": config.task, "trials": trials, "seed": seed}, kind="trials")
    record_setup(batch, resources)
    reports: list[dict[str, Any]] = []
    for i in range(trials):
        trial_seed = seed + i
        trial_config = replace_config(config, source=f"sim:{trial_seed}", seed=trial_seed)
        record = RunRecord.create(batch.folder, f"{config.task}_sim{trial_seed:04d}")
        record.write_yaml("config.yaml", trial_config.model_dump(mode="json"), key="config")
        record.begin(
            {
                "task": resources.task.name,
                "source": trial_config.source,
                "mode": trial_config.mode,
                "run_dir": str(record.folder),
            }
        )
        outcome = run_once(trial_config, resources, record)
        reports.append(outcome.report)
        batch.event(
            "trial",
            "end",
            seed=trial_seed,
            status=outcome.status,
            outcome=trial_outcome(outcome.report)[0],
            stopped_at=outcome.stopped_at,
            error=outcome.report.get("error"),
        )
        if on_trial is not None:
            on_trial(i, outcome.report)
    summary = {
        "task": config.task,
        "seed": seed,
        "batch_dir": str(batch.folder),
        "setup_ms": {k: round(v, 3) for k, v in resources.setup_ms.items()},
        **summarize_trials(reports, min_success),
        "runs": [
            {
                "source": r.get("source"),
                "outcome": trial_outcome(r)[0],
                "status": r.get("status"),
                "stage": r.get("stopped_at"),
                "category": r.get("failure_category"),
                "capture_to_first_command_ms": r.get("capture_to_first_command_ms"),
                "sim_check": r.get("sim_check"),
                **({"kinematic_check": r["kinematic_check"]} if "kinematic_check" in r else {}),
                "error": r.get("error"),
                "run_dir": r.get("run_dir"),
            }
            for r in reports
        ],
    }
    batch.write_json("trials.json", summary, key="trials")
    error = batch_error(summary)
    counts = {k: summary[k] for k in ("trials", "successes", "unchecked", "failed", "passed")}
    batch.finish(
        {
            "status": "ok" if error is None else status_of(error),
            **counts,
            "exit_code": 0 if error is None else error.exit_code,
            **({} if error is None else {"error": error.one_line()}),
        }
    )
    return summary


def batch_error(summary: dict[str, Any]) -> RuntimeFailure | None:
    """The error of a batch that did not pass (exit 1), None for one that did; the counts
    are the summary's to say, the error says only what was missed."""
    if summary["passed"]:
        return None
    unchecked = summary["unchecked"]
    also = f" ({unchecked} unchecked, which never count as successes)" if unchecked else ""
    if summary["min_success"] is None:
        return RuntimeFailure(
            f"the batch did not pass: not every trial succeeded{also}",
            hint="--min-success RATE accepts a batch whose success rate reaches RATE (0-1)",
        )
    return RuntimeFailure(
        f"the batch did not pass: a success rate of {summary['success_rate']:.0%} is below "
        f"--min-success {summary['min_success']:g}{also}"
    )


def replace_config(config: RunConfig, **changes: Any) -> RunConfig:
    """A copy of ``config`` with top-level fields changed (validated)."""
    return RunConfig.model_validate({**config.model_dump(), **changes})
