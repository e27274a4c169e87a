"""Helpers of the run tests (a module of its own: ``conftest`` names clash across folders)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from yoeo_robot.calibration.result import Calibration, write_calibration
from yoeo_robot.camera import CameraInfo
from yoeo_robot.drivers.config import ControlConfig
from yoeo_robot.geometry import make_T
from yoeo_robot.sim.world import default_world
from yoeo_robot.trajectory import JointTrajectory


def write_test_calibration(
    path: Path,
    base_T_camera: np.ndarray,
    *,
    serial: str = "sim-tripod",
    robot: str = "j2n6s300",
    robot_id: str | None = None,
    true_base_T_camera: np.ndarray | None = None,
) -> Path:
    """A calibration file as ``calibrate`` writes it (``simulation`` block when ``true_...``;
    ``robot_id``: the arm it was made with, None for a file that does not say)."""
    world = default_world(0)
    calibration = Calibration(
        base_T_camera=np.asarray(base_T_camera, dtype=float),
        camera=CameraInfo(serial, "test camera", world.intrinsics, np.zeros(5)),
        robot=robot,
        robot_id=robot_id,
        board={"squares_x": 5, "squares_y": 7},
        method="test",
        samples=15,
        residual_mm=0.3,
        residual_deg=0.01,
        created_utc="2025-01-01T00:00:00Z",
        simulation=None
        if true_base_T_camera is None
        else {"error_mm": 0.0, "error_deg": 0.0, "true_base_T_camera": true_base_T_camera.tolist()},
    )
    return write_calibration(calibration, path)


def sample_calibration(path: Path, scene_meta: dict, offset=(0.6, -0.25, 0.0)) -> Path:
    """A calibration that puts a sample scene's object ``offset`` in front of the arm (the
    sample's world frame moved to the base frame)."""
    base_T_camera = make_T(None, offset) @ np.asarray(scene_meta["world_T_camera"], dtype=float)
    return write_test_calibration(path, base_T_camera, serial="sample-camera")


def run_cli(
    *args: str, cwd: Path, env: dict | None = None, timeout: float = 240
) -> subprocess.CompletedProcess:
    """``yoeo-robot ARGS`` in a fresh process (``env`` added to this one's)."""
    return subprocess.run(
        [sys.executable, "-m", "yoeo_robot.cli.app", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        env=None if env is None else {**os.environ, **env},
    )


def one_json(stdout: str) -> dict:
    """The one JSON object a ``--json`` command printed (and nothing else)."""
    lines = [line for line in stdout.splitlines() if line.strip()]
    assert len(lines) == 1, stdout
    return json.loads(lines[0])


def read_result(folder: Path) -> dict:
    """A record's ``result.json``."""
    return json.loads((folder / "result.json").read_text())


def line_trajectory(q0, q1, n: int) -> JointTrajectory:
    """``n`` samples over 1 s on the straight joint line from ``q0`` to ``q1``."""
    t = np.linspace(0.0, 1.0, n)
    q = np.asarray(q0) + np.outer(t, np.asarray(q1) - np.asarray(q0))
    qd = np.tile(np.asarray(q1) - np.asarray(q0), (n, 1))
    return JointTrajectory(t=t, q=q, qd=qd, qdd=np.zeros_like(q))


class FollowingArm:
    """A stand-in for a connected arm in ``execute_plan`` tests: it follows every move
    exactly (no jump allowed at a move's start) and keeps what it was given; ``senses``
    says whether its fingers report where they stopped. Subclasses give the fingers."""

    def __init__(self, senses: bool = True):
        self.config = SimpleNamespace(control=ControlConfig())
        self.q = np.zeros(6)
        self.senses_grasp = senses
        self.given: list[JointTrajectory] = []

    def joint_positions(self):
        return self.q.copy()

    def execute(self, trajectory, *, compliance=None, guard=None):
        np.testing.assert_allclose(trajectory.q[0], self.q, atol=1e-9)  # no jump
        self.given.append(trajectory)
        self.q = trajectory.q[-1].copy()
        return SimpleNamespace(status="completed", compliance=None, guard=None)
