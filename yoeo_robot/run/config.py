"""The resolved configuration of one ``yoeo-robot run`` (written to ``config.yaml``).

Sections can come from a YAML file (``--config FILE``, validated with file:line:col
errors); command-line options override them. Lengths in metres, angles in degrees.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from yoeo_robot.config import StrictModel, load_yaml_model
from yoeo_robot.segmentation.base import SegmentationConfig
from yoeo_robot.sim.lab import LabErrorSpec

__all__ = [
    "MODES",
    "ExecutionConfig",
    "PerceptionConfig",
    "PlanningConfig",
    "RunConfig",
    "SimConfig",
    "load_run_config",
]

MODES = ("dry-run", "mock", "real")


class PerceptionConfig(StrictModel):
    """The network and what it is shown."""

    model: str | None = Field(default=None, description="checkpoint; None = the shipped model")
    device: str = Field(default="cpu", description="cpu, cuda or auto")
    precision: str = Field(
        default="auto",
        description="network arithmetic: auto (bf16 on a GPU that has it, else fp32), fp32, bf16",
    )
    compile: bool = Field(
        default=False,
        description="compile the network with torch.compile at load (tens of "
        "seconds once; faster calls after)",
    )
    network_points: int | None = Field(
        default=None, ge=256, description="points through the network (None: its training count)"
    )
    input_points: int = Field(
        default=16384,
        ge=256,
        description="the object's view is resampled evenly to this many points (as in training)",
    )
    context_margin_m: float = Field(
        default=0.05,
        ge=0.0,
        le=0.3,
        description="points within the object's box grown by this margin are shown",
    )
    dense: bool | None = Field(
        default=None,
        description="every point of the view through the network in each pass, in random "
        "subsets of network_points (one batch), instead of one random subset per pass; "
        "None: dense when the task's target is a mounted part (a knob, a fixed handle, a "
        "button), whose few dozen points one subset would thin to a handful",
    )
    passes: int = Field(
        default=5,
        ge=1,
        le=16,
        description="network passes on different random subsets of the view, parts merged",
    )
    dense_passes: int = Field(
        default=1,
        ge=1,
        le=16,
        description="network passes when dense (each sees every point)",
    )
    merge: Literal["best", "consensus"] = Field(
        default="consensus",
        description="how one part's estimates from the passes become one: best = the "
        "highest-scoring; consensus = the one nearest the others, scored by how many passes "
        "found it",
    )
    target_prior: float = Field(
        default=0.5,
        ge=0.0,
        le=5.0,
        description="log-odds added to the task's target class before each point's class "
        "is chosen: the task says the object has such a part (0 = the network alone)",
    )
    refine: bool = Field(
        default=True,
        description="snap each part's grasped faces onto its own observed points",
    )
    oracle: bool = Field(
        default=False,
        description="take the parts from the capture's labels instead of the network "
        "(labelled sources only: sim, scene files)",
    )


class PlanningConfig(StrictModel):
    """Planning options beyond the task file."""

    robot: str = "j2n6s300"
    max_targets: int = Field(
        default=4,
        ge=1,
        le=20,
        description="parts of the task's class tried: best score first, then nearest the "
        "workspace centre",
    )
    object_box: bool = Field(
        default=True, description="check collisions against the segmented object's box"
    )


class SimConfig(StrictModel):
    """The simulated workspace (``--source sim``)."""

    lab: LabErrorSpec = Field(
        default_factory=LabErrorSpec,
        description="a lab's errors in the physics world (arm kinematics, camera, depth, "
        "object physics), drawn per world seed; each spread can be set to 0. The "
        "kinematic world is exact.",
    )

    world_seed: int = Field(default=0, ge=0, description="the simulated workspace's seed")
    points: int | None = Field(
        default=None,
        ge=1000,
        le=2_000_000,
        description="cloud size (None: every valid depth pixel, as a real sensor gives)",
    )
    real_time: bool = Field(default=False, description="mock arm at true speed")
    world: Literal["kinematic", "physics"] = Field(
        default="kinematic",
        description="what the mock arm moves in: kinematic (the plan's joint log projected "
        "onto the true joint, fast) or physics (a MuJoCo arm, hand and object, judged by "
        "where the part's joint ends)",
    )


class ExecutionConfig(StrictModel):
    """How the plan's gripper steps are executed."""

    close_mode: Literal["force", "position"] = "force"
    next_after_empty_grasp: bool = Field(
        default=True,
        description="when the fingers close on nothing at the grasp (a force close that runs "
        "to fully closed, on an arm whose fingers report it: the physics and real arms), "
        "open them, go back along the reach and the approach, and plan on the next "
        "candidate part; false: go on with the motion",
    )


class RunConfig(StrictModel):
    """Everything one run used."""

    task: str
    source: str = "sim"
    mode: Literal["dry-run", "mock", "real"] = "mock"
    driver: str | None = Field(default=None, description="driver config (path or name)")
    calibration: str | None = Field(default=None, description="calibration file used")
    tasks_dir: str | None = None
    intrinsics: str | None = None
    runs_dir: str = "runs"
    seed: int = 0
    pictures: bool = True
    rerun: str | None = None
    assume_yes: bool = False
    segmentation: SegmentationConfig = Field(default_factory=SegmentationConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    planning: PlanningConfig = Field(default_factory=PlanningConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    execution: ExecutionConfig = Field(default_factory=ExecutionConfig)


class RunConfigFile(StrictModel):
    """The sections a ``--config`` YAML may hold."""

    segmentation: SegmentationConfig = Field(default_factory=SegmentationConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    planning: PlanningConfig = Field(default_factory=PlanningConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    execution: ExecutionConfig = Field(default_factory=ExecutionConfig)


def load_run_config(path: str | Path | None) -> RunConfigFile:
    """The sections of a ``--config`` file (defaults when ``path`` is None)."""
    if path is None:
        return RunConfigFile()
    return load_yaml_model(path, RunConfigFile)
