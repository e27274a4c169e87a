"""``run --mock-arm --world physics``: the run moves a MuJoCo arm and physics judges it."""

from __future__ import annotations

import json

import pytest
from run_helpers import one_json, run_cli, write_test_calibration

from yoeo_robot.sim.physics.judge import FAILURE_KINDS
from yoeo_robot.sim.world import default_world


@pytest.fixture(scope="module")
def physics_calibration(tmp_path_factory):
    """The simulated workspace's calibration as made with the physics arm (robot.id)."""
    world = default_world(0)
    path = tmp_path_factory.mktemp("calibration") / "camera_to_base.yaml"
    return write_test_calibration(
        path, world.base_T_camera, robot_id="physics", true_base_T_camera=world.base_T_camera
    )


def test_a_physics_run_is_judged_by_the_world_and_recorded(tmp_path, physics_calibration):
    args = (
        "run", "--task", "drawer", "--mock-arm", "--world", "physics", "--oracle",
        "--seed", "0", "--calibration", str(physics_calibration), "--json",
    )  # fmt: skip
    result = run_cli(*args, cwd=tmp_path)
    report = one_json(result.stdout)
    assert report["world"] == "physics"
    assert result.returncode in (0, 1, 5), result.stderr
    check = report.get("sim_check")
    assert check is not None and check["world"] == "physics", report
    if check["success"]:
        assert result.returncode == 0 and check["category"] is None
        assert check["motion"] >= check["threshold"]
    else:
        assert result.returncode != 0 and check["category"] in FAILURE_KINDS
    # the kinematic check of the same joint log sits beside it, for comparison
    assert report["kinematic_check"]["target_class"] == "slider_drawer"
    physics = report["physics"]
    assert physics["aimed_part"] is not None
    assert any(v != 0 for v in physics["lab_errors"]["encoder_offset_deg"])
    folder = tmp_path / "runs"
    (run_dir,) = [p for p in folder.iterdir() if p.is_dir()]
    for name in ("physics.png", "physics_timeline.csv", "sim_check.json", "scene.png"):
        assert (run_dir / name).is_file(), name
    saved = json.loads((run_dir / "sim_check.json").read_text())
    assert saved["category"] == check["category"]
    header = (run_dir / "physics_timeline.csv").read_text().splitlines()[0]
    assert "part_joint" in header and "finger_on_part" in header


@pytest.mark.parametrize(
    ("extra", "other"),
    [(("--dry-run",), "--dry-run"), (("--mock-arm", "--real-time"), "--real-time")],
)
def test_the_physics_world_needs_the_simulated_arm_on_simulated_time(tmp_path, extra, other):
    result = run_cli("run", "--task", "drawer", "--world", "physics", *extra, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "--world physics" in result.stderr and other in result.stderr
    assert not (tmp_path / "runs").exists()
