"""One calibration run end to end, as the ``calibrate`` command performs it.

:func:`open_rig` opens the arm (mock on a simulated clock, or a driver file) and the camera
(the simulated tripod camera, or a RealSense); :func:`calibrate` collects, saves the
samples, solves and writes the calibration; :func:`recompute` does the same from a saved
samples folder; :func:`check` reports how well an existing calibration predicts the board.
The calibration file is written only after a successful solve (and atomically), so a
failed run never replaces a good file; the file it replaces is kept beside it
(``camera_to_base.yaml.prev``), and the outcome says how far the new one lies from it.

Each calibration's samples go to a new folder ``<calibration folder>/samples/<UTC>``; of
those folders only the newest :data:`KEEP_SAMPLE_SETS` are kept (``--keep-samples N``).
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yoeo_robot.calibration.board import Board
from yoeo_robot.calibration.camera import open_realsense_camera, parse_camera_spec
from yoeo_robot.calibration.collect import CollectConfig, collect_samples, teach_samples
from yoeo_robot.calibration.intrinsics import DEFAULT_INTRINSICS_MODE
from yoeo_robot.calibration.joint_offsets import DEFAULT_JOINT_OFFSETS_MODE
from yoeo_robot.calibration.pipeline import (
    CheckReport,
    MethodReport,
    check_calibration,
    compare_methods,
    solve_samples,
)
from yoeo_robot.calibration.poses import PoseTarget
from yoeo_robot.calibration.result import (
    DEFAULT_CALIBRATION_NAME,
    Calibration,
    ReplacedCalibration,
    load_calibration,
    replace_calibration,
)
from yoeo_robot.calibration.samples import SampleSet, load_samples, save_samples
from yoeo_robot.calibration.solve import DEFAULT_METHOD, HandEyeResult
from yoeo_robot.camera import ColorCamera
from yoeo_robot.errors import UsageError

__all__ = [
    "KEEP_SAMPLE_SETS",
    "SIM_WORLDS",
    "CalibrateOutcome",
    "Rig",
    "calibrate",
    "check",
    "default_output_path",
    "new_samples_dir",
    "open_rig",
    "prune_sample_sets",
    "recompute",
]

KEEP_SAMPLE_SETS = 3
"""How many of the newest sample folders ``calibrate`` keeps by default."""
SIM_WORLDS = ("kinematic", "physics")
"""The simulated worlds a mock-arm calibration runs in (``calibrate --world``)."""
_STAMPED = re.compile(r"^(\d{8}T\d{6}Z)(?:_(\d+))?$")

Report = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


@dataclass
class Rig:
    """The opened arm, camera and robot model (and, in simulation, the true camera pose and
    the arm's true kinematic errors: encoder offsets (6,) [rad], joint origin length
    errors (7,) [m]; for the report only)."""

    arm: object
    camera: ColorCamera
    robot: object
    truth_base_T_camera: np.ndarray | None
    truth_encoder_offset_rad: np.ndarray | None = None
    truth_link_length_delta_m: np.ndarray | None = None


@contextmanager
def open_rig(
    *,
    mock_arm: bool,
    driver_config: str | None,
    camera_spec: str | None,
    board: Board,
    seed: int = 0,
    drivers_dir: str | Path | None = None,
    world: str = "kinematic",
    lab=None,
) -> Iterator[Rig]:
    """Open the arm and the camera; both are closed (the arm stopped) on the way out.

    Exactly one of ``mock_arm`` and ``driver_config``. The mock runs on a simulated clock
    (faster than real time) with the driver's safety layer as always. ``camera_spec``:
    ``sim`` (default with a mock arm; only with one), ``realsense`` or ``realsense:SERIAL``
    (default otherwise).

    ``world`` (simulation only): ``kinematic`` (the exact simulated world of ``seed`` and
    the mock arm), or ``physics``: the world of ``seed`` with a lab's errors
    (:class:`~yoeo_robot.sim.lab.LabErrorSpec` defaults) and the arm a MuJoCo physics arm
    built with them (:func:`~yoeo_robot.drivers.physics.open_physics_driver`, backend
    ``physics``, at the robot's Home, no object); the board is drawn where the physics
    arm's tool truly is, through the camera's true intrinsics. ``lab`` (a
    :class:`~yoeo_robot.sim.lab.LabErrorSpec`, physics only) replaces those defaults.
    """
    from yoeo_robot.drivers import SimClock, open_driver
    from yoeo_robot.drivers.config import load_driver_config, resolve_driver_config_path
    from yoeo_robot.planning.robot import load_robot

    if mock_arm == (driver_config is not None):
        raise UsageError("give exactly one of --mock-arm or --driver-config FILE")
    config = load_driver_config(resolve_driver_config_path(driver_config or "mock", drivers_dir))
    is_mock = config.type == "mock"
    kind, serial = parse_camera_spec(camera_spec or ("sim" if is_mock else "realsense"))
    if kind == "sim" and not is_mock:
        raise UsageError("--camera sim needs the mock arm (--mock-arm or a mock driver file)")
    if world not in SIM_WORLDS:
        raise UsageError(f"unknown --world {world!r} (valid: {', '.join(SIM_WORLDS)})")
    if lab is not None and world != "physics":
        raise UsageError("a lab's errors are for the physics world (--world physics)")
    robot = load_robot(config.robot)
    if world == "physics":
        if not (is_mock and kind == "sim"):
            raise UsageError("--world physics needs the mock arm and the simulated camera")
        with _physics_rig(robot, board, seed, lab) as rig:
            yield rig
        return
    clock = SimClock() if is_mock else None
    with open_driver(config, clock=clock) as arm:
        if kind == "sim":
            from yoeo_robot.sim.camera import SimBoardCamera
            from yoeo_robot.sim.world import default_world

            world = default_world(seed)
            camera: ColorCamera = SimBoardCamera(world, board, arm, np.random.default_rng(seed))
            truth = world.base_T_camera
            kinematics = (world.lab.encoder_offset_rad, world.lab.link_length_delta_m)
        else:
            camera = open_realsense_camera(serial)
            truth = None
            kinematics = (None, None)
        try:
            yield Rig(arm, camera, robot, truth, *kinematics)
        finally:
            camera.close()


@contextmanager
def _physics_rig(robot, board: Board, seed: int, lab=None) -> Iterator[Rig]:
    """The ``--world physics`` rig: a lab's world of ``seed`` (``lab``, default
    ``LabErrorSpec()``) and its physics arm."""
    import mujoco

    from yoeo_robot.drivers.physics import open_physics_driver
    from yoeo_robot.sim.camera import SimBoardCamera
    from yoeo_robot.sim.lab import LabErrorSpec
    from yoeo_robot.sim.physics.world import PhysicsWorld
    from yoeo_robot.sim.world import default_world

    world = default_world(seed, lab=lab if lab is not None else LabErrorSpec())
    physics = PhysicsWorld.build(robot.name, table=world.table, lab=world.lab, arm_q=robot.home_q)
    with open_physics_driver(physics) as arm:

        def tool_pose() -> np.ndarray:
            # the world advances lazily to the clock's now on a reading; the tool site is
            # then brought to the state's positions (a step leaves it one substep behind)
            arm.read_state()
            mujoco.mj_kinematics(physics.model, physics.data)
            return physics.tool_pose()

        camera = SimBoardCamera(world, board, arm, np.random.default_rng(seed), tool_pose=tool_pose)
        try:
            yield Rig(
                arm,
                camera,
                robot,
                world.base_T_camera,
                world.lab.encoder_offset_rad,
                world.lab.link_length_delta_m,
            )
        finally:
            camera.close()


def default_output_path(calibration_dir: str | Path | None = None) -> Path:
    """``camera_to_base.yaml`` in the calibration folder (search order), or in
    ``./calibration`` when only the copy bundled with the package was found."""
    from yoeo_robot.config.paths import resolve_dir

    resolved = resolve_dir("calibration", calibration_dir)
    folder = Path.cwd() / "calibration" if resolved.source == "bundled" else resolved.path
    return folder / f"{DEFAULT_CALIBRATION_NAME}.yaml"


def new_samples_dir(out_path: Path, stamp: str) -> Path:
    """``<folder of the output>/samples/<stamp>``, with a counter if it exists already."""
    base = out_path.parent / "samples" / stamp.replace(":", "").replace("-", "")
    candidate, k = base, 1
    while candidate.exists():
        candidate = base.with_name(f"{base.name}_{k}")
        k += 1
    return candidate


def prune_sample_sets(samples_root: Path, keep: int, *, spare: Path | None = None) -> list[Path]:
    """Delete all but the newest ``keep`` sample folders that ``calibrate`` made in
    ``samples_root`` (named by their UTC time, holding a ``samples.json``); ``spare`` is
    never deleted. Other folders and files are left alone. Returns the folders deleted,
    oldest first."""
    if keep < 1:
        raise UsageError(f"keep at least 1 sample set, not {keep}")
    if not samples_root.is_dir():
        return []
    stamped = []
    for folder in samples_root.iterdir():
        match = _STAMPED.match(folder.name)
        if match and folder.is_dir() and (folder / "samples.json").is_file():
            stamped.append(((match.group(1), int(match.group(2) or 0)), folder))
    stamped.sort()
    old = [folder for _, folder in stamped[: max(0, len(stamped) - keep)]]
    spared = None if spare is None else spare.resolve()
    removed = []
    for folder in old:
        if folder.resolve() != spared:
            shutil.rmtree(folder)
            removed.append(folder)
    return removed


@dataclass(frozen=True)
class CalibrateOutcome:
    """A finished calibration: the file written, the solve, the samples behind it, the
    file it replaced and the older sample folders deleted."""

    calibration: Calibration
    result: HandEyeResult
    sample_set: SampleSet
    path: Path
    samples_dir: Path
    methods: list[MethodReport] | None
    replaced: ReplacedCalibration | None = None
    removed_samples: tuple[Path, ...] = ()

    def to_json(self) -> dict:
        """The ``calibrate --json`` object (``camera_to_base`` = ``base_T_camera``)."""
        c = self.calibration
        out = {
            "camera_to_base": np.round(c.base_T_camera, 10).tolist(),
            "samples": c.samples,
            "method": c.method,
            "residual_mm": round(c.residual_mm, 4),
            "residual_deg": round(c.residual_deg, 5),
            "path": str(self.path),
            "samples_dir": str(self.samples_dir),
            "views": len(self.sample_set.samples),
            "rejected": c.rejected,
            "skipped": [{"name": n, "reason": r} for n, r in self.sample_set.skipped],
            "flagged": self.result.flagged,
            "dropped": list(self.result.dropped),
            "sample_residuals": c.sample_residuals,
            "tool_T_board": None
            if c.tool_T_board is None
            else np.round(c.tool_T_board, 10).tolist(),
            "camera": c.camera.serial,
            "robot": c.robot,
            "created_utc": c.created_utc,
        }
        out["intrinsics"] = None if c.intrinsics is None else c.intrinsics.to_dict()
        out["joint_offsets"] = None if c.joint_offsets is None else c.joint_offsets.to_dict()
        if c.simulation is not None:
            for key, value in c.simulation.items():
                if key != "true_base_T_camera":
                    out[key] = value
        if self.methods is not None:
            out["methods"] = [m.to_dict() for m in self.methods]
        out["replaced"] = None if self.replaced is None else self.replaced.to_dict()
        out["removed_samples"] = [str(p) for p in self.removed_samples]
        return out


def _finish(
    sample_set: SampleSet,
    samples_dir: Path,
    out_path: Path,
    *,
    method: str,
    drop: int,
    compare: bool,
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
    joint_offsets: str = DEFAULT_JOINT_OFFSETS_MODE,
) -> CalibrateOutcome:
    calibration, result = solve_samples(
        sample_set,
        method=method,
        drop=drop,
        samples_dir=str(samples_dir),
        intrinsics=intrinsics,
        joint_offsets=joint_offsets,
    )
    methods = compare_methods(sample_set, drop=drop, intrinsics=intrinsics) if compare else None
    path, replaced = replace_calibration(calibration, out_path)
    from dataclasses import replace

    return CalibrateOutcome(
        replace(calibration, path=path), result, sample_set, path, samples_dir, methods, replaced
    )


def calibrate(
    rig: Rig,
    board: Board,
    *,
    targets: Sequence[PoseTarget] | None,
    teach_prompt: Callable[[int], bool] | None = None,
    out_path: Path,
    samples_dir: Path | None = None,
    method: str = DEFAULT_METHOD,
    drop: int = 0,
    compare: bool = False,
    config: CollectConfig = CollectConfig(),
    report: Report = _quiet,
    keep_samples: int = KEEP_SAMPLE_SETS,
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
    joint_offsets: str = DEFAULT_JOINT_OFFSETS_MODE,
) -> CalibrateOutcome:
    """Collect samples at ``targets`` (or taught with ``teach_prompt``), save them, solve,
    write the calibration to ``out_path``. The samples are saved before the solve, so a run
    that fails the solve can be recomputed with ``--from-samples`` once fixed.
    ``intrinsics``: ``solve`` the colour intrinsics from the views, or use the camera's
    ``nominal`` ones (:func:`~yoeo_robot.calibration.pipeline.board_views`);
    ``joint_offsets``: ``solve`` (refine the joint zero offsets and link lengths with the
    camera pose) or ``off`` (:func:`~yoeo_robot.calibration.pipeline.solve_samples`).

    Without ``samples_dir`` the samples go to a new folder under ``<out_path's
    folder>/samples/``, and after a successful solve only the newest ``keep_samples``
    folders there are kept (see :func:`prune_sample_sets`).
    """
    if (targets is None) == (teach_prompt is None):
        raise UsageError("give exactly one of a pose list or teach mode")
    if targets is not None:
        sample_set = collect_samples(
            rig.arm,
            rig.camera,
            rig.robot,
            board,
            targets,
            config,
            report=report,
            truth_base_T_camera=rig.truth_base_T_camera,
        )
    else:
        assert teach_prompt is not None
        sample_set = teach_samples(
            rig.arm,
            rig.camera,
            rig.robot,
            board,
            teach_prompt,
            config,
            report=report,
            truth_base_T_camera=rig.truth_base_T_camera,
        )
    from dataclasses import replace

    sample_set = replace(
        sample_set,
        truth_encoder_offset_rad=rig.truth_encoder_offset_rad,
        truth_link_length_delta_m=rig.truth_link_length_delta_m,
    )
    folder = samples_dir or new_samples_dir(out_path, sample_set.created_utc)
    save_samples(sample_set, folder)
    report(f"samples saved in {folder}")
    outcome = _finish(
        sample_set,
        folder,
        out_path,
        method=method,
        drop=drop,
        compare=compare,
        intrinsics=intrinsics,
        joint_offsets=joint_offsets,
    )
    if samples_dir is not None:
        return outcome
    removed = prune_sample_sets(folder.parent, keep_samples, spare=folder)
    return replace(outcome, removed_samples=tuple(removed))


def recompute(
    samples_dir: Path,
    *,
    out_path: Path,
    method: str = DEFAULT_METHOD,
    drop: int = 0,
    compare: bool = False,
    config: CollectConfig = CollectConfig(),
    intrinsics: str = DEFAULT_INTRINSICS_MODE,
    joint_offsets: str = DEFAULT_JOINT_OFFSETS_MODE,
) -> CalibrateOutcome:
    """Solve again from a saved samples folder (images re-detected) and write the file."""
    sample_set = load_samples(samples_dir, detection=config.detection)
    return _finish(
        sample_set,
        samples_dir,
        out_path,
        method=method,
        drop=drop,
        compare=compare,
        intrinsics=intrinsics,
        joint_offsets=joint_offsets,
    )


def check(
    rig: Rig,
    board: Board,
    calibration_path: Path,
    *,
    targets: Sequence[PoseTarget],
    config: CollectConfig = CollectConfig(),
    report: Report = _quiet,
) -> tuple[Calibration, CheckReport]:
    """Visit ``targets`` and report how well the calibration in ``calibration_path``
    predicts the board (it must be for this camera and robot)."""
    calibration = load_calibration(
        calibration_path,
        expect_camera=rig.camera.info.serial,
        expect_robot=getattr(rig.robot, "name", None),
    )
    sample_set = collect_samples(
        rig.arm,
        rig.camera,
        rig.robot,
        board,
        targets,
        config,
        report=report,
        truth_base_T_camera=rig.truth_base_T_camera,
    )
    return calibration, check_calibration(calibration, sample_set)
