"""The run pipeline end to end on generated scenes, and every bad input it must refuse."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from run_helpers import sample_calibration, write_test_calibration

from yoeo_robot.run.config import PerceptionConfig, RunConfig
from yoeo_robot.run.pipeline import run_task
from yoeo_robot.scene import read_scene
from yoeo_robot.synth.samples import samples_dir

SAMPLE = samples_dir() / "drawer_cabinet.npz"
REPO = Path(__file__).resolve().parents[2]


def _config(tmp_path: Path, **fields) -> RunConfig:
    fields.setdefault("runs_dir", str(tmp_path / "runs"))
    return RunConfig(**fields)


def _oracle(tmp_path: Path, calibration: Path, **fields) -> RunConfig:
    """A run on the scene's labelled parts (the stages after perception alone), with
    ``calibration``; a drawer task unless ``fields`` say otherwise."""
    fields.setdefault("task", "drawer")
    return _config(
        tmp_path,
        calibration=str(calibration),
        perception=PerceptionConfig(oracle=True),
        **fields,
    )


def _events(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]


def _result(run_dir: Path) -> dict:
    return json.loads((run_dir / "result.json").read_text())


def test_drawer_on_the_mock_arm(tmp_path, sim_calibration):
    config = _oracle(
        tmp_path,
        sim_calibration,
        source="sim:0",
        mode="mock",
    )
    outcome = run_task(config)
    report = outcome.report
    assert outcome.status == "ok" and outcome.exit_code == 0, report.get("error")
    assert report["sim_check"]["success"], report["sim_check"]["message"]
    assert report["sim_check"]["motion"] >= 0.18
    assert report["target"]["class_name"] == "slider_drawer"
    assert report["plan"]["duration_s"] > 1.0 and report["capture_to_first_command_ms"] > 0
    run = outcome.run_dir
    for name in (
        "config.yaml",
        "events.jsonl",
        "input.npz",
        "segmentation.npz",
        "segmentation.json",
        "predictions.json",
        "calibration.yaml",
        "driver.yaml",
        "plan/plan.json",
        "plan/trajectory.npz",
        "execution.json",
        "sim_check.json",
        "scene.png",
        "result.json",
    ):
        assert (run / name).is_file(), name
    logs = sorted((run / "execution").glob("*.npz"))
    assert [p.stem.split("_", 1)[1] for p in logs] == [
        "approach",
        "reach",
        "motion",
        "back_off",
        "retreat",
    ]
    assert read_scene(run / "input.npz").num_points == report["capture"]["num_points"]
    assert yaml.safe_load((run / "config.yaml").read_text())["task"] == "drawer"
    ended = {e["stage"] for e in _events(run) if e["event"] == "end"}
    assert {
        "capture",
        "segment",
        "perceive",
        "target",
        "plan",
        "safety",
        "execute",
        "check",
    } <= ended
    assert _result(run)["status"] == "ok" and "plan" in _result(run)["files"]


def test_a_bucket_handle_is_raised_on_the_shipped_models_labels(tmp_path, sim_calibration):
    """The shipped model's labels, through the arch fit: the handle is grasped at its apex
    and raised about its pivots (checked against the simulated truth)."""
    config = _config(
        tmp_path, calibration=str(sim_calibration), task="hinge_handle", source="sim:0",
        mode="mock", pictures=False,
    )  # fmt: skip
    outcome = run_task(config)
    report = outcome.report
    assert outcome.status == "ok", report.get("error")
    assert report["sim_check"]["success"], report["sim_check"]["message"]
    target = report["parts"][report["target"]["index"]]
    assert target["class_name"] == "hinge_handle" and target["found_by"] == "arch fit"


def test_dry_run_plans_and_draws_without_an_arm(tmp_path, sim_calibration):
    config = _oracle(
        tmp_path,
        sim_calibration,
        task="hinge_handle",
        source="sim:1",
        mode="dry-run",
    )
    outcome = run_task(config)
    assert outcome.status == "ok", outcome.report.get("error")
    assert "connect" not in outcome.report["timings_ms"]
    assert "execution" not in outcome.report and "sim_check" not in outcome.report
    assert (outcome.run_dir / "plan" / "plan.json").is_file()
    assert (outcome.run_dir / "scene.png").stat().st_size > 10_000
    assert not (outcome.run_dir / "execution").exists()


def test_the_network_path_with_an_untrained_model(tmp_path, tiny_model, monkeypatch):
    from yoeo_robot.parts import CLASS_IDS
    from yoeo_robot.perception.estimator import Estimator

    priors, masks = [], []
    predict = Estimator.predict

    def predict_and_note(self, points, colors=None, class_prior=None, part_mask=None):
        priors.append(class_prior)
        masks.append((len(points), part_mask))
        return predict(self, points, colors, class_prior=class_prior, part_mask=part_mask)

    monkeypatch.setattr(Estimator, "predict", predict_and_note)
    import yoeo_robot.run.perception as run_perception

    modes = []
    merge = run_perception.merge_parts

    def merge_and_note(parts, **kwargs):
        modes.append((kwargs["mode"], kwargs["passes"]))
        return merge(parts, **kwargs)

    monkeypatch.setattr(run_perception, "merge_parts", merge_and_note)
    calibration = sample_calibration(tmp_path / "cal.yaml", read_scene(SAMPLE).meta)
    config = _config(
        tmp_path,
        task="drawer",
        source=f"file:{SAMPLE}",
        mode="dry-run",
        calibration=str(calibration),
        perception=PerceptionConfig(model=str(tiny_model), network_points=1024, merge="best"),
        pictures=False,
    )
    outcome = run_task(config)
    report = outcome.report
    # an untrained network finds parts or none; either way the record holds what it saw
    assert report["perception_ms"]["network"] > 0
    predictions = json.loads((outcome.run_dir / "predictions.json").read_text())
    assert predictions["view_points"] > 1000 and predictions["network_points"] == 1024
    # every pass favours the task's target class by the configured log-odds
    assert priors == [{CLASS_IDS["slider_drawer"]: 0.5}] * PerceptionConfig().passes
    assert modes == [("best", PerceptionConfig().passes)]  # the configured merge, all passes
    # the table points the view takes in are context only: never a part's
    segmented = np.load(outcome.run_dir / "segmentation.npz")["object_index"]
    view = np.load(outcome.run_dir / "predictions.npz")["view_index"]
    on_object = np.isin(view, segmented)
    assert 0 < np.count_nonzero(on_object) < len(view)
    for n, mask in masks:
        assert n == len(view) and np.array_equal(mask, on_object)
    assert not np.any(np.load(outcome.run_dir / "predictions.npz")["sem_label"][~on_object])
    if outcome.status != "ok":
        assert report["stopped_at"] in ("target", "plan") and report["exit_code"] in (3, 4)


def _fails(outcome, stage: str, code: int, *needles: str, runs: Path | None = None) -> dict:
    """The checks of a failed run; ``runs``: its runs folder, which a failure found before
    the run started (``setup``) must leave without a record."""
    report = outcome.report
    assert outcome.status != "ok" and outcome.exit_code == code, report
    assert report["stopped_at"] == stage and "\n" not in report["error"]
    for needle in needles:
        assert needle in report["error"], report["error"]
    if stage == "setup":  # found before the run started: no record at all
        assert outcome.run_dir is None and report["run_dir"] is None
        assert runs is not None
        assert not runs.exists() or not any(runs.iterdir()), list(runs.iterdir())
    else:
        assert _result(outcome.run_dir)["stopped_at"] == stage
    return report


def test_no_calibration(tmp_path, monkeypatch):
    # an empty calibration folder first in the search order (a local one may exist)
    (tmp_path / "home" / "calibration").mkdir(parents=True)
    monkeypatch.setenv("YOEO_ROBOT_HOME", str(tmp_path / "home"))
    monkeypatch.chdir(tmp_path)
    outcome = run_task(_config(tmp_path, task="drawer", source="sim:0", mode="mock"))
    _fails(outcome, "setup", 3, "no calibration", "calibrate --mock-arm", runs=tmp_path / "runs")


def test_calibration_of_another_camera_or_robot(tmp_path, sim_calibration):
    other = tmp_path / "other.yaml"
    text = sim_calibration.read_text().replace("serial: sim-tripod", "serial: '777'")
    other.write_text(text)
    outcome = run_task(_config(tmp_path, task="drawer", mode="mock", calibration=str(other)))
    _fails(outcome, "setup", 3, "camera", "'777'", runs=tmp_path / "runs")
    robot = tmp_path / "robot.yaml"
    robot.write_text(sim_calibration.read_text().replace("model: j2n6s300", "model: j2s6s300"))
    outcome = run_task(_config(tmp_path, task="drawer", mode="mock", calibration=str(robot)))
    _fails(outcome, "setup", 3, "robot", "j2s6s300", runs=tmp_path / "runs")


def test_a_calibration_made_with_another_arm_is_refused_before_motion(tmp_path, sim_calibration):
    """The calibration's robot.id must be the connected arm's (the mock's id is ``mock``):
    a calibration of another arm (as a copied file, robot.id edited) stops the run at
    connect, exit 3, with the hint to calibrate, before anything moved."""
    other = tmp_path / "other_arm.yaml"
    text = sim_calibration.read_text()
    assert "id: null" in text
    other.write_text(text.replace("id: null", "id: arm-PJ00900006161"))
    outcome = run_task(_oracle(tmp_path, other, source="sim:0", mode="mock", pictures=False))
    _fails(outcome, "connect", 3, "robot.id", "arm-PJ00900006161", "'mock'", "recalibrate")
    assert "nothing moved" in outcome.report["error"]
    assert "execution" not in outcome.report and "plan" not in outcome.report


def test_unknown_task_lists_the_known_ones(tmp_path, sim_calibration):
    outcome = run_task(_config(tmp_path, task="fly", mode="mock", calibration=str(sim_calibration)))
    _fails(outcome, "setup", 3, "unknown task 'fly'", "drawer", "hinge_lid", runs=tmp_path / "runs")


def test_corrupt_input_file(tmp_path):
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04garbage")
    calibration = write_test_calibration(tmp_path / "cal.yaml", np.eye(4), serial="x")
    outcome = run_task(
        _oracle(
            tmp_path,
            calibration,
            source=f"file:{broken}",
            mode="dry-run",
        )
    )
    _fails(outcome, "capture", 3, "broken.npz", "not a readable .npz")


def test_no_object_in_the_workspace(tmp_path):
    calibration = sample_calibration(
        tmp_path / "cal.yaml", read_scene(SAMPLE).meta, (2.2, 0.0, 0.0)
    )
    outcome = run_task(
        _oracle(
            tmp_path,
            calibration,
            source=f"file:{SAMPLE}",
            mode="dry-run",
        )
    )
    _fails(outcome, "segment", 3, "no object in the workspace box")
    assert (outcome.run_dir / "input.npz").is_file() and (outcome.run_dir / "scene.png").is_file()


def test_no_part_of_the_task_class_lists_what_was_found(tmp_path):
    calibration = sample_calibration(tmp_path / "cal.yaml", read_scene(SAMPLE).meta)
    outcome = run_task(
        _oracle(
            tmp_path,
            calibration,
            task="hinge_handle",
            source=f"file:{SAMPLE}",
            mode="dry-run",
            pictures=False,
        )
    )
    _fails(outcome, "target", 3, "needs a hinge_handle", "slider_drawer")


def test_target_out_of_reach_is_a_safety_refusal(tmp_path):
    calibration = sample_calibration(
        tmp_path / "cal.yaml", read_scene(SAMPLE).meta, (1.6, 0.0, 0.0)
    )
    config = _oracle(
        tmp_path,
        calibration,
        source=f"file:{SAMPLE}",
        mode="dry-run",
        pictures=False,
    )
    config.segmentation.workspace.max_m = (2.5, 0.75, 1.3)
    outcome = run_task(config)
    _fails(outcome, "plan", 4, "unreachable")
    assert outcome.status == "refused"
    # each candidate tried, and why it was refused, stay in the record
    attempts = _result(outcome.run_dir)["plan_attempts"]
    assert attempts and all("unreachable" in a["refused"] for a in attempts)
    events = [json.loads(line) for line in (outcome.run_dir / "events.jsonl").open()]
    (start,) = [e for e in events if e.get("stage") == "plan" and e.get("event") == "start"]
    plain = [a["target_index"] for a in attempts if a["grasps"] == "plain"]
    assert plain == start["candidates"]


def test_driver_library_not_found(tmp_path, sim_calibration):
    driver = tmp_path / "arm.yaml"
    driver.write_text("type: kinova_usb\nlibrary_path: /nonexistent/USBCommandLayerUbuntu.so\n")
    outcome = run_task(
        _oracle(
            tmp_path,
            sim_calibration,
            mode="real",
            driver=str(driver),
            source="sim:0",
        )
    )
    _fails(outcome, "connect", 3, "Kinova SDK library not found", "library_path")


@pytest.fixture(scope="module")
def emulator_sdk(tmp_path_factory) -> Path:
    """Kinova's SDK emulator (the driver tests' C source), compiled here."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler to build the Kinova SDK emulator")
    out = tmp_path_factory.mktemp("sdk") / "libkinova_emulator.so"
    source = REPO / "tests" / "drivers" / "emulator" / "kinova_emulator.c"
    subprocess.run(
        [compiler, "-shared", "-fPIC", "-O1", "-o", str(out), str(source), "-lm"], check=True
    )
    return out


def test_a_real_arm_never_moves_without_confirmation(
    tmp_path, sim_calibration, emulator_sdk, monkeypatch
):
    import dataclasses

    from yoeo_robot.run import stages

    real_plan = stages.plan_target

    def noted(*args, **kwargs):
        plan = real_plan(*args, **kwargs)
        return dataclasses.replace(plan, notes=(*plan.notes, "the arm stays where it ends"))

    monkeypatch.setattr(stages, "plan_target", noted)
    driver = tmp_path / "arm.yaml"
    driver.write_text(f"type: kinova_usb\nlibrary_path: {emulator_sdk}\n")
    config = _oracle(
        tmp_path,
        sim_calibration,
        source="sim:0",
        mode="real",
        driver=str(driver),
        pictures=False,
    )
    outcome = run_task(config, confirm=None)
    _fails(outcome, "confirm", 4, "confirmation", "nothing moved")
    asked = []
    outcome = run_task(config, confirm=lambda prompt: asked.append(prompt) or False)
    _fails(outcome, "confirm", 4, "not confirmed")
    assert "real arm" in asked[0] and "slider_drawer" in asked[0]
    assert "(the arm stays where it ends)?" in asked[0]  # the plan's notes are asked about
    assert "execution" not in outcome.report


def test_rerun_without_its_extra_is_a_clear_setup_error(tmp_path, sim_calibration):
    import importlib.util

    if importlib.util.find_spec("rerun") is not None:
        pytest.skip("rerun-sdk is installed")
    config = _oracle(
        tmp_path,
        sim_calibration,
        mode="dry-run",
        rerun=str(tmp_path / "run.rrd"),
    )
    outcome = run_task(config)
    _fails(outcome, "setup", 3, "rerun-sdk", "yoeo-robot[viz]", runs=tmp_path / "runs")


def test_an_internal_error_still_finishes_the_record_and_a_batch_goes_on(
    tmp_path, sim_calibration, monkeypatch
):
    """A bug in one stage (here: segmentation raising a plain ValueError on the second trial)
    fails that run with a one-line error naming it, keeps the traceback and the result in
    its record, and the batch of trials goes on to the next scene."""
    from yoeo_robot.run import stages
    from yoeo_robot.run.trials import run_trials

    real = stages.segment
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ValueError("a bug in segmentation")
        return real(*args, **kwargs)

    monkeypatch.setattr(stages, "segment", flaky)
    config = _oracle(
        tmp_path,
        sim_calibration,
        source="sim:0",
        mode="mock",
    )
    summary = run_trials(config, 3, 0)
    assert summary["trials"] == 3 and summary["successes"] == 2
    bad = [r for r in summary["runs"] if r["status"] != "ok"]
    assert len(bad) == 1 and bad[0]["source"] == "sim:1"
    assert "internal error in stage segment: ValueError: a bug in segmentation" in bad[0]["error"]
    run_dir = Path(bad[0]["run_dir"])
    result = _result(run_dir)
    assert result["internal_error"] is True and result["exit_code"] == 1
    assert result["stopped_at"] == "segment" and "traceback" in result["files"]
    assert "ValueError: a bug in segmentation" in (run_dir / "traceback.txt").read_text()


def test_a_hand_that_closes_on_nothing_backs_out_and_tries_the_next_part(
    tmp_path, sim_calibration, monkeypatch
):
    """A mock arm whose fingers say what they hold, and always close on nothing: every
    candidate knob of the oven is grasped once, the hand backs out along its way in each
    time, no held motion is ever sent, and the run fails naming the empty grasp."""
    from yoeo_robot.drivers.mock import MockArm

    monkeypatch.setattr(MockArm, "senses_grasp", True)
    config = _oracle(tmp_path, sim_calibration, source="sim:7300", mode="mock", task="hinge_knob")
    outcome = run_task(config)
    report = outcome.report
    assert outcome.status != "ok" and outcome.exit_code == 1
    assert "closed on nothing" in report["error"]
    empty = report["empty_grasps"]
    tried = [e["target_index"] for e in empty]
    assert len(tried) >= 2 and len(set(tried)) == len(tried)  # each candidate once
    assert [e.get("then") for e in empty[:-1]] == tried[1:]
    names = [s["name"] for s in report["execution"]["segments"]]
    assert "motion" not in names
    assert names.count("grasp") == len(tried) == names.count("withdraw") == names.count("return")
    assert [s["index"] for s in report["execution"]["segments"]] == list(range(len(names)))
    q_end = np.asarray(
        np.load(sorted((outcome.run_dir / "execution").glob("*_return.npz"))[-1])["q_measured"]
    )[-1]
    np.testing.assert_allclose(np.degrees(q_end), report["q_start_deg"], atol=0.5)
    assert _result(outcome.run_dir)["status"] != "ok"
