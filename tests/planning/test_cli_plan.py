"""``yoeo-robot plan`` end to end, in a subprocess."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from yoeo_robot.geometry import invert, make_T, rotation_about
from yoeo_robot.planning.examples import example

REPO = Path(__file__).resolve().parents[2]


def run_cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "yoeo_robot.cli.app", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def _write_parts(path: Path, parts, box=None) -> Path:
    data = {"parts": [p.to_dict() for p in parts]}
    if box is not None:
        data["object_box"] = box.to_dict()
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_plan_writes_files_and_one_json_object(tmp_path):
    scene = example("drawer")
    parts = _write_parts(tmp_path / "parts.json", scene.parts, scene.object_box)
    out = tmp_path / "out"
    result = run_cli("plan", "--task", "drawer", "--parts", str(parts), "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    report = json.loads(lines[0])
    assert report["task"] == "drawer" and report["handle_index"] == 1
    assert [s["name"] for s in report["segments"]][:3] == ["prepare", "approach", "reach"]
    for name in ("plan.json", "trajectory.npz", "trajectory.csv"):
        assert (out / name).is_file()
    assert json.loads((out / "plan.json").read_text())["summary"]["samples"] > 100


def test_camera_frame_parts_with_calibration_give_the_same_plan(tmp_path):
    scene = example("drawer")
    base_T_camera = make_T(rotation_about([1.0, 0.2, 0.3], 2.0), [0.1, -0.6, 0.7])
    camera_T_base = invert(base_T_camera)
    camera_parts = [p.transformed(camera_T_base, "camera") for p in scene.parts]
    parts = _write_parts(tmp_path / "parts.json", camera_parts)
    calibration = tmp_path / "camera_to_base.yaml"
    rows = "\n".join(f"  - [{', '.join(f'{v:.17g}' for v in row)}]" for row in base_T_camera)
    calibration.write_text(f"method: test\nbase_T_camera:\n{rows}\n", encoding="utf-8")
    result = run_cli(
        "plan",
        "--task",
        "drawer",
        "--parts",
        str(parts),
        "--base-from-camera",
        str(calibration),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    with_cal = json.loads(result.stdout)
    base = _write_parts(tmp_path / "base.json", scene.parts)
    direct = json.loads(run_cli("plan", "--task", "drawer", "--parts", str(base), "--json").stdout)
    np.testing.assert_allclose(with_cal["grasp_pose"], direct["grasp_pose"], atol=1e-9)


def test_q_start_and_human_output(tmp_path):
    scene = example("hinge_knob")
    parts = _write_parts(tmp_path / "parts.json", scene.parts, scene.object_box)
    q = "275.3,167.6,57.4,240.8,82.8,75.8"
    result = run_cli("plan", "--task", "hinge_knob", "--parts", str(parts), "--q-start", q)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    assert "hinge_knob" in result.stderr and "duration" in result.stderr


def test_unknown_task_lists_known(tmp_path):
    parts = _write_parts(tmp_path / "parts.json", example("drawer").parts)
    result = run_cli("plan", "--task", "drawr", "--parts", str(parts))
    assert result.returncode == 3
    assert "known: drawer, hinge_handle" in result.stderr


def test_bad_inputs_exit_3(tmp_path):
    parts = _write_parts(tmp_path / "parts.json", example("drawer").parts)
    bad_cal = tmp_path / "cal.yaml"
    bad_cal.write_text(
        "base_T_camera:\n  - [2, 0, 0, 0]\n  - [0, 1, 0, 0]\n  - [0, 0, 1, 0]\n  - [0, 0, 0, 1]\n",
        encoding="utf-8",
    )
    result = run_cli(
        "plan", "--task", "drawer", "--parts", str(parts), "--base-from-camera", str(bad_cal)
    )
    assert result.returncode == 3
    assert f"{bad_cal}:2:" in result.stderr and "rotation" in result.stderr
    result = run_cli("plan", "--task", "drawer", "--parts", str(parts), "--q-start", "1,2,3")
    assert result.returncode == 3 and "6 comma-separated" in result.stderr
    (tmp_path / "broken.json").write_text('[{"class_id": 5}]', encoding="utf-8")
    result = run_cli("plan", "--task", "drawer", "--parts", str(tmp_path / "broken.json"))
    assert result.returncode == 3 and "parts[0]" in result.stderr


def test_unreachable_exits_4(tmp_path):
    scene = example("drawer")
    far = [dataclasses.replace(p, t=p.t + np.array([1.2, 0.0, 0.0])) for p in scene.parts]
    parts = _write_parts(tmp_path / "parts.json", far)
    result = run_cli("plan", "--task", "drawer", "--parts", str(parts))
    assert result.returncode == 4, result.stderr
    assert "Traceback" not in result.stderr


def test_imports_stay_light():
    code = (
        "import sys, yoeo_robot.planning, yoeo_robot.cli.plan, yoeo_robot.planning.task; "
        "heavy = [m for m in ('pinocchio', 'toppra', 'coal') if m in sys.modules]; "
        "assert not heavy, heavy"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
