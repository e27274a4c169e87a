"""``replay`` of records cut short, damaged or edited: a record cut after every stage says
what it misses (and its plan replays once it has one), any damaged file is named (exit 3),
an edited trajectory CSV is refused (the npz is what runs), ``--json`` prints one object
even when the record cannot be read, and the arm must be the one calibrated."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from run_helpers import one_json, read_result, run_cli

from yoeo_robot.run.config import PerceptionConfig, RunConfig
from yoeo_robot.run.pipeline import run_task
from yoeo_robot.run.replay import replay_run
from yoeo_robot.runs import inspect_run, load_run

# What each stage of a mock run on a sim scene writes, in order; a record cut after a stage
# holds the files of that stage and of every one before it.
WRITES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("start", ("config.yaml", "result.json")),
    ("setup", ("calibration.yaml", "driver.yaml")),
    ("connect", ()),
    ("scene", ()),
    ("capture", ("input.npz", "sim_truth.json")),
    ("segment", ("segmentation.json", "segmentation.npz")),
    ("perceive", ("predictions.json", "predictions.npz")),
    ("target", ()),
    ("plan", ("plan/plan.json", "plan/trajectory.npz", "plan/trajectory.csv")),
    ("safety", ()),
    ("record", ()),
    ("execute", ("execution.json", "execution")),
    ("check", ("sim_check.json",)),
)


@pytest.fixture(scope="module")
def full_record(tmp_path_factory, arm_calibration) -> Path:
    """A whole record of a drawer run on the mock arm (pictures included)."""
    work = tmp_path_factory.mktemp("full")
    config = RunConfig(
        task="drawer",
        source="sim:2",
        mode="mock",
        calibration=str(arm_calibration),
        perception=PerceptionConfig(oracle=True),
        runs_dir=str(work / "runs"),
    )
    outcome = run_task(config)
    assert outcome.status == "ok", outcome.report.get("error")
    assert outcome.run_dir is not None
    contents = inspect_run(outcome.run_dir)
    assert contents.complete and not contents.missing and not contents.damaged
    assert not contents.leftovers and not (outcome.run_dir / ".result-reserve").exists()
    return outcome.run_dir


def cut_after(full: Path, stage: str, dest: Path) -> Path:
    """``full`` as it stood when its run was killed right after ``stage``: the files of the
    later stages gone, ``result.json`` still ``running``, the log ending with that stage."""
    shutil.copytree(full, dest)
    names = [n for _, files in WRITES for n in files]
    kept = [n for s, files in WRITES[: [s for s, _ in WRITES].index(stage) + 1] for n in files]
    for name in [*names, "scene.png"]:
        if name not in kept and (dest / name).exists():
            if (dest / name).is_dir():
                shutil.rmtree(dest / name)
            else:
                (dest / name).unlink()
    lines = (full / "events.jsonl").read_text().splitlines(keepends=True)
    end = [
        i
        for i, line in enumerate(lines)
        if json.loads(line)["stage"] == stage and json.loads(line)["event"] == "end"
    ]
    (dest / "events.jsonl").write_text("".join(lines[: end[-1] + 1] if end else []))
    final = read_result(full)
    header = {k: final[k] for k in ("task", "source", "mode", "run_dir")}
    (dest / "result.json").write_text(json.dumps({"status": "running", "kind": "run", **header}))
    return dest


def test_a_record_cut_after_each_stage_says_what_it_misses_and_replays_its_plan(
    full_record, tmp_path
):
    replays = tmp_path / "replays"
    planned = False
    for stage, _ in WRITES:
        planned = planned or stage == "plan"
        cut = cut_after(full_record, stage, tmp_path / f"cut_{stage}")
        contents = load_run(cut).contents
        assert not contents.complete and contents.status == "running", stage
        assert contents.missing == () and contents.damaged == {}, (stage, contents)
        later = [n for s, f in WRITES[[s for s, _ in WRITES].index(stage) + 1 :] for n in f]
        assert set(contents.not_written) <= set(later), (stage, contents.not_written)
        if stage not in ("execute", "check"):
            assert "execution.json" in contents.not_written, stage
        assert "cut short" in contents.describe()
        outcome = replay_run(cut, driver="mock", runs_dir=replays)
        report = outcome.report
        assert report["replayed_record"]["complete"] is False
        if planned:
            assert outcome.exit_code == 0, (stage, report.get("error"))
            assert report["execution"]["completed"]
        else:
            assert outcome.exit_code == 3 and report["stopped_at"] == "setup", stage
            assert "no plan to replay" in report["error"] and "cut short" in report["error"]
    # the command line: one JSON object, exit 3, for a record cut before its plan
    result = run_cli("replay", str(tmp_path / "cut_perceive"), "--mock-arm", "--json", cwd=tmp_path)
    assert result.returncode == 3, result.stderr
    report = one_json(result.stdout)
    assert report["status"] == "failed" and "no plan to replay" in report["error"]
    assert "plan/plan.json" in report["replayed_record"]["not_written"]


def _damage(folder: Path, name: str, how: str) -> None:
    path = folder / name
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "garble":
        path.write_text("{this is: [not valid")


@pytest.mark.parametrize(
    ("name", "how"),
    [
        ("result.json", "truncate"),
        ("config.yaml", "garble"),
        ("calibration.yaml", "truncate"),
        ("plan/plan.json", "truncate"),
        ("plan/trajectory.csv", "empty"),
        ("input.npz", "truncate"),
        ("execution/04_motion.npz", "truncate"),
        ("scene.png", "truncate"),
    ],
)
def test_any_damaged_record_file_is_named_and_nothing_moves(full_record, tmp_path, name, how):
    record = tmp_path / "record"
    shutil.copytree(full_record, record)
    _damage(record, name, how)
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    assert outcome.exit_code == 3, outcome.report
    assert name in outcome.report["error"], outcome.report["error"]
    assert "execution" not in outcome.report


def test_a_plan_json_with_a_key_missing_is_named(full_record, tmp_path):
    record = tmp_path / "record"
    shutil.copytree(full_record, record)
    plan = json.loads((record / "plan/plan.json").read_text())
    del plan["segments"]
    (record / "plan/plan.json").write_text(json.dumps(plan))
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    assert outcome.exit_code == 3 and "plan/plan.json" in outcome.report["error"]
    assert "KeyError" in outcome.report["error"]


def test_a_truncated_or_empty_trajectory_is_exit_3_naming_it(full_record, tmp_path):
    """Once an internal BadZipFile (exit 1), and an empty file read as Ctrl-C (exit 130)."""
    for how in ("truncate", "empty"):
        record = tmp_path / how
        shutil.copytree(full_record, record)
        _damage(record, "plan/trajectory.npz", how)
        result = run_cli("--debug", "replay", str(record), "--mock-arm", "--json", cwd=tmp_path)
        assert result.returncode == 3, (how, result.stderr)
        report = one_json(result.stdout)
        assert "plan/trajectory.npz: damaged record file" in report["error"]
        assert "interrupted" not in result.stderr and "internal error" not in result.stderr


def test_an_edited_trajectory_csv_is_refused_the_npz_is_what_runs(full_record, tmp_path):
    record = tmp_path / "record"
    shutil.copytree(full_record, record)
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    assert outcome.exit_code == 0
    assert outcome.report["plan_source"] == {"trajectory": "plan/trajectory.npz", "csv": "matches"}
    csv_path = record / "plan/trajectory.csv"
    lines = csv_path.read_text().splitlines(keepends=True)
    cells = lines[200].split(",")
    cells[3] = f"{float(cells[3]) + 0.2:.9g}"  # joint 2, 0.2 rad further at sample 199
    lines[200] = ",".join(cells)
    csv_path.write_text("".join(lines))
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    report = outcome.report
    assert outcome.exit_code == 3 and report["stopped_at"] == "setup", report
    assert "plan/trajectory.csv: disagrees with trajectory.npz" in report["error"]
    assert "sample 199" in report["error"] and "q2_rad" in report["error"]
    assert "trajectory replay executes" in report["error"] and "execution" not in report
    # without its CSV the record replays its npz (and says so)
    csv_path.unlink()
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    assert outcome.exit_code == 0 and outcome.report["plan_source"]["csv"] == "missing"
    assert "plan/trajectory.csv" in outcome.report["replayed_record"]["missing"]


def test_replay_json_is_one_object_when_the_record_cannot_be_read(tmp_path):
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "missing", tmp_path / "empty"):
        result = run_cli("replay", str(folder), "--mock-arm", "--json", cwd=tmp_path)
        assert result.returncode == 3, result.stderr
        report = one_json(result.stdout)
        assert report["status"] == "failed" and report["stopped_at"] == "load"
        assert report["replay_of"] == str(folder) and report["run_dir"] is None
        assert report["exit_code"] == 3 and str(folder) in report["error"]
    assert not (tmp_path / "runs").exists()  # nothing replayed: no replay record


def test_a_replay_on_another_arm_than_the_calibrated_one_is_refused(full_record, tmp_path):
    record = tmp_path / "record"
    shutil.copytree(full_record, record)
    calibration = record / "calibration.yaml"
    calibration.write_text(calibration.read_text().replace("id: mock", "id: arm-7"))
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays")
    assert outcome.exit_code == 3 and outcome.report["stopped_at"] == "connect"
    assert "robot.id" in outcome.report["error"] and "'arm-7'" in outcome.report["error"]
    assert "execution" not in outcome.report


def test_a_kinematic_record_replays_in_the_physics_world_and_is_judged_there(full_record, tmp_path):
    outcome = replay_run(full_record, driver="mock", runs_dir=tmp_path / "replays", world="physics")
    report = outcome.report
    assert report.get("world") == "physics" and report["driver"] == "physics"
    check = report["sim_check"]
    assert check["world"] == "physics" and isinstance(check["success"], bool)
    # 0 when physics says the drawer opened; else the failure's exit (1, or 5 for a stop)
    assert (outcome.exit_code == 0) == check["success"], report.get("error")
    assert report["execution"]["segments"], "the recorded plan ran"
    assert "joints_start" in report["physics"]
    folder = outcome.run_dir
    assert (folder / "sim_check.json").exists() and (folder / "physics_timeline.csv").exists()
    assert read_result(folder)["replay_of"] == str(full_record)


def test_a_physics_replay_needs_a_simulated_record_and_the_simulated_arm(full_record, tmp_path):
    record = tmp_path / "record"
    shutil.copytree(full_record, record)
    (record / "sim_truth.json").unlink()
    outcome = replay_run(record, driver="mock", runs_dir=tmp_path / "replays", world="physics")
    assert outcome.exit_code == 3 and "sim_truth.json" in outcome.report["error"]
    assert "execution" not in outcome.report
    real = replay_run(full_record, driver="kinova_usb", runs_dir=tmp_path / "r2", world="physics")
    assert real.exit_code == 3 and "simulated arm" in real.report["error"]
    assert "execution" not in real.report
