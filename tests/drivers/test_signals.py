"""SIGINT, SIGTERM and SIGHUP stop the arm alike: signals sent to real child processes.

Each child drives a mock arm on the real clock (``signal_child.py``, or the whole
``yoeo-robot run`` for the run record); the signal comes 1-1.5 s into the motion. The stop
must go out (zero velocity, FIFO erased), be measured (the log ends with readings after it,
the arm at rest), and the exit code must be 128 + the signal.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from driver_helpers import make_arm, move

from yoeo_robot.drivers import ExecutionLog, SimClock
from yoeo_robot.drivers.log import PHASE_STOP
from yoeo_robot.errors import Interrupted
from yoeo_robot.planning.planner import Segment
from yoeo_robot.run.execute import execute_plan

CHILD = Path(__file__).parent / "signal_child.py"
REPO = Path(__file__).resolve().parents[2]
REST_DEG_S = 0.5


def _default_signals() -> None:
    """In the child: SIGHUP as a terminal would leave it (this process may run under nohup,
    which the child would inherit, and an ignored SIGHUP stays ignored)."""
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _mock_calibration(path: Path) -> Path:
    """The simulated workspace's true calibration, made with the mock arm (a fresh clone has
    no calibration/camera_to_base.yaml)."""
    from yoeo_robot.calibration.result import Calibration, write_calibration
    from yoeo_robot.camera import CameraInfo
    from yoeo_robot.sim.world import default_world

    world = default_world(0)
    calibration = Calibration(
        base_T_camera=world.base_T_camera,
        camera=CameraInfo("sim-tripod", "test camera", world.intrinsics, np.zeros(5)),
        robot="j2n6s300",
        robot_id="mock",
        board={"squares_x": 5, "squares_y": 7},
        method="test",
        samples=15,
        residual_mm=0.3,
        residual_deg=0.01,
        created_utc="2025-01-01T00:00:00Z",
        simulation={
            "error_mm": 0.0,
            "error_deg": 0.0,
            "true_base_T_camera": world.base_T_camera.tolist(),
        },
    )
    return write_calibration(calibration, path)


def _start_child(out: Path, *args: str) -> subprocess.Popen:
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen(
        [sys.executable, str(CHILD), str(out), *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )
    line = proc.stdout.readline()  # "ready": connected, the move starts now
    assert line.strip() == "ready", proc.communicate(timeout=30)
    return proc


def _finish(proc: subprocess.Popen, out: Path) -> dict:
    _, err = proc.communicate(timeout=60)
    result = json.loads((out / "result.json").read_text())
    result["returncode"] = proc.returncode
    result["stderr"] = err
    return result


def _assert_stopped_and_measured(log: ExecutionLog) -> None:
    """The log ends with the stop: zero commanded, and the last reading at rest."""
    assert log.status == "interrupted"
    assert log.phase[-1] == PHASE_STOP
    assert not log.qd_commanded[-1].any()
    assert np.rad2deg(np.abs(log.qd_measured[-1])).max() <= REST_DEG_S
    assert log.stop_check is not None and log.stop_check["at_rest"] is True
    # the arm was moving when the signal came (1-1.5 s into a 6 s move)
    tracked = log.phase != PHASE_STOP
    assert 80 <= int(tracked.sum()) <= 400
    assert np.rad2deg(np.abs(log.qd_measured[tracked][-1])).max() > 2.0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_each_stop_signal_stops_the_arm_and_exits_128_plus_signal(tmp_path, signum):
    proc = _start_child(tmp_path)
    time.sleep(1.2)
    proc.send_signal(signum)
    result = _finish(proc, tmp_path)
    assert result["returncode"] == 128 + signum, result
    assert result["status"] == "Interrupted"
    assert f"interrupted by {signal.Signals(signum).name}" in result["message"]
    assert "arm stopped: at rest" in result["message"]
    log = ExecutionLog.load_npz(tmp_path / "log.npz")
    _assert_stopped_and_measured(log)


def test_a_second_signal_during_the_stop_does_not_skip_it(tmp_path):
    proc = _start_child(tmp_path)
    time.sleep(1.2)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.03)  # the driver is now stopping the arm and waiting for it to rest
    proc.send_signal(signal.SIGINT)
    time.sleep(0.03)
    proc.send_signal(signal.SIGTERM)
    result = _finish(proc, tmp_path)
    assert result["returncode"] == 143, result  # the first signal is the one reported
    assert "Traceback" not in result["stderr"]
    _assert_stopped_and_measured(ExecutionLog.load_npz(tmp_path / "log.npz"))


def test_a_signal_while_connected_and_idle_exits_and_stops(tmp_path):
    proc = _start_child(tmp_path, "--idle")
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    result = _finish(proc, tmp_path)
    assert result["returncode"] == 143, result
    assert "SIGTERM received" in result["message"]
    assert result["erase_count"] >= 1  # close() sent the stop sequence


def test_sighup_ignored_at_start_stays_ignored(tmp_path):
    # nohup starts a process with SIGHUP ignored: the driver must not take that back
    proc = _start_child(tmp_path, "--ignore-sighup")
    time.sleep(0.5)
    proc.send_signal(signal.SIGHUP)
    time.sleep(0.3)
    assert proc.poll() is None, "an ignored SIGHUP ended the process"
    proc.send_signal(signal.SIGTERM)
    result = _finish(proc, tmp_path)
    assert result["returncode"] == 143, result


def test_a_frozen_process_is_named_as_such(tmp_path):
    # SIGSTOP for 1 s mid-motion: the arm's FIFO runs dry and it stops on its own; the
    # driver must say the process stalled, not that a joint is off the plan
    proc = _start_child(tmp_path)
    time.sleep(1.2)
    proc.send_signal(signal.SIGSTOP)
    time.sleep(1.0)
    proc.send_signal(signal.SIGCONT)
    result = _finish(proc, tmp_path)
    assert result["returncode"] == 5, result
    assert "the process stalled for" in result["message"]
    assert "from the plan" not in result["message"]
    assert result["stop_check"]["at_rest"] is True


# ---------------------------------------------------------------------- in process


def test_sigterm_in_process_is_interrupted_143():
    before = signal.getsignal(signal.SIGTERM)
    clock = SimClock()
    arm = make_arm(clock=clock)
    assert signal.getsignal(signal.SIGTERM) is not before  # routed while connected
    clock.call_at(clock.now() + 0.5, lambda now: signal.raise_signal(signal.SIGTERM))
    with pytest.raises(Interrupted) as info:
        arm.execute(move(arm, [30, 0, 0, 0, 0, 0]))
    assert info.value.exit_code == 143 and info.value.signum == signal.SIGTERM
    assert arm.erase_count == 1
    arm.close()
    assert signal.getsignal(signal.SIGTERM) is before


def test_ctrl_c_during_a_gripper_move_marks_the_segment_interrupted():
    clock = SimClock()
    arm = make_arm(clock=clock)
    plan = SimpleNamespace(
        segments=(
            Segment(kind="gripper", name="grasp", description="close", command="close"),
            Segment(kind="gripper", name="release", description="open", command="open"),
        )
    )
    clock.call_at(clock.now() + 0.5, lambda now: signal.raise_signal(signal.SIGINT))
    runs = []
    with pytest.raises(Interrupted) as info:
        execute_plan(arm, plan, runs, close_mode="force")
    assert info.value.exit_code == 130 and "during a gripper move" in str(info.value)
    assert [r.status for r in runs] == ["interrupted"]
    summary = runs[0].summary()
    assert summary["status"] == "interrupted" and summary["stop_check"]["at_rest"] is True
    arm.close()


# ---------------------------------------------------------------------- the whole run


def _wait_for_first_command(runs: Path, proc: subprocess.Popen, timeout_s: float) -> Path:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        for events in runs.glob("*/events.jsonl"):
            if '"first_command"' in events.read_text():
                return events.parent
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run did not start moving in time")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_run_on_the_mock_arm_stops_on_the_signal_and_keeps_its_record(tmp_path, signum):
    runs = tmp_path / "runs"
    command = [sys.executable, "-m", "yoeo_robot.cli.app", "run", "--task", "drawer"]
    command += ["--mock-arm", "--real-time", "--no-pictures", "--runs-dir", str(runs)]
    command += ["--calibration", str(_mock_calibration(tmp_path / "camera_to_base.yaml"))]
    proc = subprocess.Popen(
        command,
        cwd=REPO,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "200"},
        preexec_fn=_default_signals,
    )
    record = _wait_for_first_command(runs, proc, timeout_s=240)
    # the hand's pre-shape comes first (closure 0.7 at the mock's 0.7 per second: 1 s), then
    # 1.5 s into the approach move (3.5 s)
    time.sleep(2.5)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    result = json.loads((record / "result.json").read_text())
    assert result["status"] == "interrupted" and result["exit_code"] == 128 + signum
    segments = json.loads((record / "execution.json").read_text())
    last = segments[-1]
    assert last["kind"] == "move" and last["status"] == "interrupted"
    assert last["log"]["stop_check"]["at_rest"] is True
    log = ExecutionLog.load_npz(record / "execution" / f"{last['index']:02d}_{last['name']}.npz")
    _assert_stopped_and_measured(log)


def test_the_watchdog_remembers_a_pause_after_it_checked_again():
    """After the whole process was paused, the watchdog's thread may check again before the
    control loop wakes: the pause it saw still names the stall (the frozen-process test
    above, under load)."""
    from yoeo_robot.drivers.base import Watchdog
    from yoeo_robot.drivers.clock import SimClock

    dog = Watchdog(SimClock(), 0.05, lambda gap, unchecked: None)
    for t in (0.0, 0.005, 0.010):
        dog.check(t)
    assert dog.paused_s(0.012, within_s=0.1) < 0.01
    dog.check(1.010)  # the first check after a 1 s pause
    assert dog.paused_s(1.011, within_s=1.0) == pytest.approx(1.0)
    assert dog.paused_s(1.011, within_s=0.0005) == pytest.approx(0.001)  # long ago: not it
