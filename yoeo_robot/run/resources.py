"""The run's setup: what stays the same between runs, loaded once by :func:`prepare`.

The task, the calibration, the robot model, the network and the driver settings are timed
apart (``setup_ms``) and never part of the capture-to-motion latency; a batch of trials
shares one :class:`RunResources`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from yoeo_robot.errors import ConfigError
from yoeo_robot.run.config import RunConfig
from yoeo_robot.runs import RunRecord

if TYPE_CHECKING:
    from yoeo_robot.calibration.result import Calibration
    from yoeo_robot.drivers.config import DriverConfig
    from yoeo_robot.drivers.safety import SafetyLimits
    from yoeo_robot.perception.estimator import Estimator
    from yoeo_robot.planning.robot import RobotModel
    from yoeo_robot.planning.task import TaskSpec
    from yoeo_robot.sim.world import SimWorld

__all__ = ["CALIBRATION_FILE", "RunResources", "dense_inference", "driver_config_for", "prepare"]

CALIBRATION_FILE = "camera_to_base.yaml"

_T = TypeVar("_T")


@dataclass
class RunResources:
    """What :func:`prepare` loads once (shared by every trial of a batch).

    Attributes:
        task: the task policy.
        robot: the arm's model.
        calibration: the calibration used.
        calibration_path: its file.
        base_T_camera: from the calibration (4,4).
        estimator: the network (None with the oracle).
        driver_config: the driver settings (the mock's for dry runs without one).
        limits: the driver's safety limits (SI units).
        world: the simulated workspace for sim sources, else None.
        setup_ms: what loading took [ms], by item.
    """

    task: TaskSpec
    robot: RobotModel
    calibration: Calibration
    calibration_path: Path
    base_T_camera: np.ndarray
    estimator: Estimator | None
    driver_config: DriverConfig
    limits: SafetyLimits
    world: SimWorld | None = None
    setup_ms: dict[str, float] = field(default_factory=dict)


def dense_inference(dense: bool | None, target_class: str) -> bool:
    """Whether the run sends every point through the network: ``dense`` when given, else
    when the task's target is a mounted part (a knob, a fixed handle, a button). Five sparse
    passes merged by consensus keep drawers apart that dense clustering joins (physics, dev
    seeds 8100-8129: drawer 24 sparse, 18 dense), but thin a knob's few dozen points to a
    handful (hinge_knob 14 sparse, 19 dense)."""
    from yoeo_robot.partfit.registry import FACE_CLASSES

    return bool(dense) if dense is not None else target_class in FACE_CLASSES


def _calibration_path(config: RunConfig) -> Path:
    from yoeo_robot.config import resolve_dir

    if config.calibration is not None:
        path = Path(config.calibration)
        if path.is_dir():
            path = path / CALIBRATION_FILE
        if not path.is_file():
            raise ConfigError(
                "calibration file not found",
                path=path,
                hint="run `yoeo-robot calibrate --mock-arm` (simulated arm) or "
                "`yoeo-robot calibrate` to make one",
            )
        return path
    folder = resolve_dir("calibration")
    path = folder.path / CALIBRATION_FILE
    if not path.is_file():
        raise ConfigError(
            f"no calibration: {CALIBRATION_FILE} not found in the calibration folder "
            f"(from {folder.source})",
            path=folder.path,
            hint="run `yoeo-robot calibrate --mock-arm` (simulated arm) or "
            "`yoeo-robot calibrate`, or pass --calibration FILE",
        )
    return path


def _expected_camera(config: RunConfig, world: SimWorld | None) -> str | None:
    from yoeo_robot.capture.base import parse_source

    spec = parse_source(config.source)
    if spec.kind == "sim" and world is not None:
        return str(world.camera_serial)
    if spec.kind == "realsense":
        return spec.argument
    return None


def _load_calibration(
    config: RunConfig, world: SimWorld | None, robot_name: str
) -> tuple[Calibration, Path]:
    from yoeo_robot.calibration import load_calibration

    path = _calibration_path(config)
    calibration = load_calibration(
        path,
        expect_camera=_expected_camera(config, world),
        expect_robot=robot_name,
        max_age_days=None,
    )
    return calibration, path


def driver_config_for(config: RunConfig) -> DriverConfig:
    """The driver settings of a run (``config.driver``, else the mock), the mock on the
    simulated clock unless ``sim.real_time``."""
    from yoeo_robot.drivers.config import load_driver_config, resolve_driver_config_path

    name = config.driver or "mock"
    loaded = load_driver_config(resolve_driver_config_path(name))
    if loaded.type == "mock":
        mock = loaded.mock.model_copy(update={"simulated_clock": not config.sim.real_time})
        updated = loaded.model_copy(update={"mock": mock})
        updated._source = loaded.source
        return updated
    return loaded


def prepare(config: RunConfig, record: RunRecord | None = None) -> RunResources:
    """Load the task, calibration, robot model, network and driver settings.

    Raises :class:`ConfigError` for an unknown task (listing the known ones), a missing or
    mismatched calibration, a bad driver file; :class:`InputError` for a missing model.
    """
    from yoeo_robot.capture.base import parse_source
    from yoeo_robot.drivers.safety import SafetyLimits
    from yoeo_robot.planning.robot import load_robot
    from yoeo_robot.planning.task import load_task

    timings: dict[str, float] = {}

    def timed(name: str, fn: Callable[[], _T]) -> _T:
        start = time.perf_counter()
        value = fn()
        timings[name] = (time.perf_counter() - start) * 1e3
        return value

    # Idle OpenMP threads (torch, Open3D) spin for a while by default; on a CPU shared with
    # other work that spinning made the network's 40 ms pass take up to 1.5 s. Set before
    # the runtimes start, and only when the user has not chosen a policy.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    spec = parse_source(config.source)
    if spec.kind == "realsense":
        from yoeo_robot.capture.realsense import import_pyrealsense2

        import_pyrealsense2()  # the missing extra is reported before anything else
    if config.rerun is not None:
        from yoeo_robot.run.pictures import check_rerun_available

        check_rerun_available()
    task = timed("task", lambda: load_task(config.task, config.tasks_dir))
    driver_config = timed("driver_config", lambda: driver_config_for(config))
    robot_name = driver_config.robot if config.driver else config.planning.robot
    robot = timed("robot", lambda: load_robot(robot_name))
    world = None
    if spec.kind == "sim":
        from yoeo_robot.sim.world import default_world

        # the physics world has a lab's errors; the kinematic one is exact
        lab = config.sim.lab if config.sim.world == "physics" and config.mode == "mock" else None
        world = timed("world", lambda: default_world(config.sim.world_seed, lab=lab))
    calibration, calibration_path = timed(
        "calibration", lambda: _load_calibration(config, world, robot.name)
    )
    robot = corrected_robot(robot, calibration)
    base_T_camera = np.asarray(calibration.base_T_camera, dtype=float)
    if world is not None:
        _check_sim_world(calibration, calibration_path, world, config.sim.world_seed)
    if record is not None:
        record.copy_file(calibration_path, "calibration.yaml", key="calibration")
        if driver_config.source is not None:
            record.copy_file(driver_config.source, "driver.yaml", key="driver")
    estimator = None
    if not config.perception.oracle:
        from yoeo_robot.perception.estimator import load_estimator

        p = config.perception
        estimator = timed(
            "model",
            lambda: load_estimator(
                p.model,
                device=p.device,
                num_points=p.network_points,
                precision=p.precision,
                compile=p.compile,
                dense=dense_inference(p.dense, task.target_class),
            ),
        )
    limits = SafetyLimits.from_config(driver_config.safety, robot.fk)
    timed("warm_up", lambda: _warm_up(robot, spec.kind))
    return RunResources(
        task=task,
        robot=robot,
        calibration=calibration,
        calibration_path=calibration_path,
        base_T_camera=base_T_camera,
        estimator=estimator,
        driver_config=driver_config,
        limits=limits,
        world=world,
        setup_ms=timings,
    )


def corrected_robot(robot: RobotModel, calibration: Calibration) -> RobotModel:
    """The robot model with the calibration's solved encoder zero offsets and link lengths
    (``calibrate --joint-offsets solve``): its ``base_T_camera`` was solved together with
    them, so the planner's kinematics must use them too. Unchanged without them."""
    solved = getattr(calibration, "joint_offsets", None)
    if solved is None or solved.source != "solved":
        return robot
    offsets = {
        int(k): float(np.radians(v)) for k, v in zip(solved.joints, solved.offset_deg, strict=True)
    }
    lengths = {
        int(k): float(v) / 1e3
        for k, v in zip(solved.length_joints, solved.length_delta_mm, strict=True)
    }
    return robot.with_corrections(offsets, lengths)


def _check_sim_world(calibration: Calibration, path: Path, world: SimWorld, seed: int) -> None:
    """A simulated calibration must come from the same simulated workspace as the view."""
    truth = (calibration.simulation or {}).get("true_base_T_camera")
    if truth is None:
        return
    T = np.asarray(truth, dtype=float)
    offset_mm = float(np.linalg.norm(T[:3, 3] - world.base_T_camera[:3, 3])) * 1e3
    if offset_mm > 1.0:
        raise ConfigError(
            f"the calibration was made in another simulated workspace: its true camera lies "
            f"{offset_mm:.0f} mm from the camera of sim world {seed}",
            path=path,
            field="simulation.true_base_T_camera",
            hint="calibrate with `yoeo-robot calibrate --mock-arm --seed N` for the world "
            "seed in use (--sim-world-seed)",
        )


def _warm_up(robot: RobotModel, source_kind: str) -> None:
    """Import the libraries the stages use now (each costs about a second on first use),
    so the run's timings measure the work, not the imports."""
    import coal  # noqa: F401
    import scipy.sparse.csgraph
    import scipy.spatial  # noqa: F401
    import toppra  # noqa: F401

    robot.fk(robot.home_q)
    if source_kind in ("sim", "file"):
        import open3d  # noqa: F401
