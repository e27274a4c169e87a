"""Task files: the shipped ones load, mistakes are reported with file:line."""

from __future__ import annotations

from pathlib import Path

import pytest

from yoeo_robot.config.paths import bundled_dir
from yoeo_robot.errors import ConfigError
from yoeo_robot.planning.task import known_tasks, load_task

SHIPPED = ["drawer", "hinge_handle", "hinge_knob", "hinge_lid"]
REPO_TASKS = Path(__file__).resolve().parents[2] / "tasks"
UNSHIPPED_TASKS = Path(__file__).resolve().parents[2] / "unshipped_tasks"


def test_shipped_tasks_load_and_are_bundled():
    assert known_tasks(REPO_TASKS) == SHIPPED
    assert sorted(p.stem for p in bundled_dir("tasks").glob("*.yaml")) == SHIPPED
    for name in SHIPPED:
        task = load_task(name, REPO_TASKS)
        assert task.name == name
    drawer = load_task("drawer", REPO_TASKS)
    assert drawer.target_class == "slider_drawer"
    assert drawer.motion.type == "line" and drawer.motion.distance_m == pytest.approx(0.20)
    assert drawer.handle is not None and drawer.handle.grasp.closing_across_bar
    assert load_task("hinge_lid", REPO_TASKS).motion.angle_deg == pytest.approx(50.0)
    assert load_task("hinge_handle", REPO_TASKS).motion.direction == "up"
    assert load_task("hinge_door", UNSHIPPED_TASKS).motion.angle_deg == pytest.approx(45.0)
    assert load_task("slider_button", UNSHIPPED_TASKS).motion.distance_m == pytest.approx(0.003)
    assert load_task("hinge_knob", REPO_TASKS).motion.angle_deg == pytest.approx(90.0)


def _with(tmp_path: Path, old: str, new: str) -> Path:
    text = (REPO_TASKS / "drawer.yaml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "drawer_typo.yaml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _line_of(path: Path, needle: str) -> int:
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if needle in line:
            return number
    raise AssertionError(needle)


def test_unknown_key_reports_file_and_line(tmp_path):
    path = _with(tmp_path, "  distance_m: 0.20", "  distanse_m: 0.20")
    with pytest.raises(ConfigError) as info:
        load_task(path)
    line = _line_of(path, "distanse_m")
    text = info.value.one_line()
    assert text.startswith(f"{path}:{line}:")
    assert "motion.distanse_m" in text and "unknown key" in text
    assert "distance_m" in text  # the valid keys are listed
    assert info.value.exit_code == 3


def test_bad_value_reports_file_and_line(tmp_path):
    path = _with(tmp_path, "  distance_m: 0.20", "  distance_m: -0.20")
    with pytest.raises(ConfigError) as info:
        load_task(path)
    assert info.value.line == _line_of(path, "distance_m: -0.20")
    assert "motion.distance_m" in info.value.one_line()


def test_unknown_class_lists_the_valid_ones(tmp_path):
    path = _with(tmp_path, "target_class: slider_drawer", "target_class: slider_drawr")
    with pytest.raises(ConfigError) as info:
        load_task(path)
    assert info.value.line == _line_of(path, "slider_drawr")
    assert "slider_drawer" in info.value.one_line() and "hinge_lid" in info.value.one_line()


def test_inconsistent_motion_is_refused(tmp_path):
    path = _with(tmp_path, "  type: line", "  type: arc")
    with pytest.raises(ConfigError) as info:
        load_task(path)
    assert "angle_deg" in info.value.one_line()


def test_parallel_grasp_axes_are_refused(tmp_path):
    path = _with(tmp_path, "  closing: [0.0, 0.0, 1.0]", "  closing: [0.0, -2.0, 0.0]")
    with pytest.raises(ConfigError) as info:
        load_task(path)
    assert "parallel" in info.value.one_line()


def test_unknown_task_lists_known(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_task("drawr", REPO_TASKS)
    assert "known: " + ", ".join(SHIPPED) in info.value.one_line()
