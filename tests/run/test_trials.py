"""Batches of trials (``run --trials``): what counts as a success, and the batch's exit code."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from run_helpers import one_json, read_result, run_cli, write_test_calibration

from yoeo_robot.errors import RuntimeFailure
from yoeo_robot.geometry import make_T
from yoeo_robot.run.trials import batch_error, summarize_trials, trial_outcome
from yoeo_robot.sim.world import default_world


def _report(status="ok", check=True, mode="mock", **extra) -> dict:
    report = {"status": status, "mode": mode, "source": "sim:0", **extra}
    if check is not None:
        report["sim_check"] = {"success": check, "message": "the knob turned"}
    return report


def test_a_trial_is_a_success_only_when_its_check_passed():
    assert trial_outcome(_report()) == ("succeeded", None)
    unchecked = _report(check=None)
    unchecked["sim_check"] = {"success": None, "message": "no simulated check for hinge_knob"}
    assert trial_outcome(unchecked) == ("unchecked", "no simulated check for hinge_knob")
    assert trial_outcome(_report(check=None, mode="dry-run"))[0] == "unchecked"
    assert trial_outcome(_report(check=None))[0] == "unchecked"
    failed = _report(status="failed", check=False, failure_category="check", error="e")
    assert trial_outcome(failed) == ("failed", None)


def test_unchecked_trials_are_counted_apart_and_fail_the_batch():
    knob = {"success": None, "message": "no simulated check for hinge_knob"}
    reports = [_report(check=None, sim_check=knob) for _ in range(3)]
    summary = summarize_trials(reports)
    assert summary["successes"] == 0 and summary["success_rate"] == 0.0
    assert summary["unchecked"] == 3 and summary["failed"] == 0
    assert summary["unchecked_reasons"] == {"no simulated check for hinge_knob": 3}
    assert summary["passed"] is False
    error = batch_error(summary)
    assert isinstance(error, RuntimeFailure) and error.exit_code == 1
    assert "3 unchecked" in error.one_line()
    assert summarize_trials(reports, min_success=0.0)["passed"] is True


@pytest.mark.parametrize(
    ("ok", "rate", "passed"),
    [(5, None, True), (4, None, False), (4, 0.8, True), (3, 0.8, False), (0, 0.0, True)],
)
def test_a_batch_passes_when_every_trial_or_min_success_succeeded(ok, rate, passed):
    reports = [_report() for _ in range(ok)]
    reports += [
        _report(status="failed", check=None, failure_category="planning", error="no plan")
        for _ in range(5 - ok)
    ]
    summary = summarize_trials(reports, min_success=rate)
    assert summary["successes"] == ok and summary["failed"] == 5 - ok
    assert summary["passed"] is passed
    assert (batch_error(summary) is None) is passed
    if not passed and rate is not None:
        assert f"below --min-success {rate:g}" in batch_error(summary).one_line()


def test_trials_that_nothing_checked_are_unchecked_and_exit_1(tmp_path, sim_calibration):
    """Dry-run trials execute nothing, so nothing checks them: the batch reports them as
    unchecked, not as successes, and exits 1 with its JSON printed; --min-success 0
    accepts it."""
    args = (
        "run", "--task", "hinge_knob", "--dry-run", "--oracle", "--trials", "2",
        "--calibration", str(sim_calibration), "--no-pictures", "--json",
    )  # fmt: skip
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    summary = one_json(result.stdout)
    assert summary["successes"] == 0 and summary["unchecked"] == 2, summary
    assert [r["outcome"] for r in summary["runs"]] == ["unchecked", "unchecked"]
    assert "dry run" in next(iter(summary["unchecked_reasons"]))
    assert "not every trial succeeded (2 unchecked" in result.stderr
    (batch,) = (tmp_path / "runs").glob("*_hinge_knob_trials")
    result_json = read_result(batch)
    assert result_json["exit_code"] == 1 and result_json["unchecked"] == 2
    assert json.loads((batch / "trials.json").read_text())["successes"] == 0
    accepted = run_cli(*args, "--min-success", "0", cwd=tmp_path)
    assert accepted.returncode == 0, accepted.stderr
    assert one_json(accepted.stdout)["passed"] is True


def test_a_batch_that_fails_every_trial_exits_1_with_its_summary(tmp_path):
    """Every trial fails (a calibration 3 m off puts the object outside the workspace, as
    the network's misses did for hinge_door): the batch exits 1 (it used to exit 0), still
    printing its summary, which counts the failures."""
    world = default_world(0)
    far = write_test_calibration(
        tmp_path / "camera_to_base.yaml", make_T(np.eye(3), [3.0, 0.0, 0.0]) @ world.base_T_camera
    )
    args = (
        "run", "--task", "drawer", "--mock-arm", "--oracle", "--trials", "2",
        "--calibration", str(far), "--no-pictures",
    )  # fmt: skip
    result = run_cli(*args, cwd=tmp_path)
    assert result.returncode == 1, result.stderr
    assert "0/2 trials succeeded (0%), 2 failed" in result.stderr, result.stderr
    assert "the batch did not pass" in result.stderr
    as_json = run_cli(*args, "--json", cwd=tmp_path)
    assert as_json.returncode == 1, as_json.stderr
    summary = one_json(as_json.stdout)
    assert summary["failed"] == 2 and summary["passed"] is False
    usage = run_cli("run", "--task", "drawer", "--mock-arm", "--min-success", "0.5", cwd=tmp_path)
    assert usage.returncode == 2 and "--min-success is for a batch" in usage.stderr


def test_one_trial_of_a_batch_replays_with_the_batch_calibration(tmp_path, arm_calibration):
    """A batch keeps one calibration copy in its folder, none in each trial's: replaying a
    trial reads the batch's."""
    args = (
        "run", "--task", "drawer", "--mock-arm", "--oracle", "--trials", "1", "--seed", "0",
        "--calibration", str(arm_calibration), "--no-pictures", "--json",
    )  # fmt: skip
    result = run_cli(*args, cwd=tmp_path)
    summary = one_json(result.stdout)
    (batch,) = (tmp_path / "runs").glob("*_drawer_trials")
    trial = Path(summary["runs"][0]["run_dir"])
    assert (batch / "calibration.yaml").is_file() and not (trial / "calibration.yaml").exists()
    replay = run_cli("replay", str(trial), "--mock-arm", "--json", cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
