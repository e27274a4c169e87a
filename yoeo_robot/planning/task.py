"""Task policies: what to grasp on which part, and how to move it (``tasks/<name>.yaml``).

Everything is written in the target part's canonical (NPCS box) frame as the scene-format
spec defines it per class (z points outward, away from the object body). Points are given
as fractions of the box extents, so ``[0, 0.5, 0.5]`` is the middle of the edge between the
+y and +z faces whatever the part's size; ``offset_m`` adds metres in the same axes.
Directions are unit vectors in that frame (normalised on load).

A task file is validated with :func:`yoeo_robot.config.load_yaml_model`: an unknown key or a
bad value is reported as ``file:line:col: field: problem``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from yoeo_robot.config import StrictModel, find_config_file, list_config_files, load_yaml_model
from yoeo_robot.parts import CLASS_NAMES, class_id

__all__ = [
    "GraspSpec",
    "GripperSpec",
    "HandleSpec",
    "MotionSpec",
    "SpeedSpec",
    "TaskSpec",
    "known_tasks",
    "load_task",
]

Vec3 = tuple[float, float, float]


def _unit(v: Vec3, what: str) -> Vec3:
    norm = math.sqrt(sum(x * x for x in v))
    if norm < 1e-9:
        raise ValueError(f"{what} must be a non-zero vector")
    return (v[0] / norm, v[1] / norm, v[2] / norm)


def _class_name(value: str) -> str:
    return CLASS_NAMES[class_id(value)]  # class_id raises ValueError listing the valid names


class GraspSpec(StrictModel):
    """Where the grasp centre goes and how the hand is turned.

    ``point`` and ``offset_m`` are in the box of the part the grasp refers to (the target, or
    the handle for a :class:`HandleSpec` grasp); ``approach`` is the direction the tool
    travels toward the grasp (tool z), ``closing`` the fingers' closing axis (tool x, made
    orthogonal to ``approach``), both in the target's frame.
    """

    point: Vec3 = Field(description="grasp point, fractions of the box extents")
    offset_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="extra offset [m]")
    approach: Vec3 = Field(description="approach direction (tool z), target frame")
    closing: Vec3 = Field(description="finger closing axis (tool x), target frame")
    closing_across_bar: bool = Field(
        default=False,
        description="for a line_fixed_handle: close across its bar (perpendicular to its x)",
    )
    approach_from_face: bool = Field(
        default=False,
        description=(
            "for a handle grasp: approach straight toward the target's face the handle stands"
            " on (a lid's top or its front edge) instead of along ``approach``"
        ),
    )
    level_offset_m: Vec3 | None = Field(
        default=None,
        description=(
            "the offset [m] used instead of offset_m when the box's z lies within"
            " level_within_deg of level (a bucket handle folded flat around its bucket)"
        ),
    )
    level_within_deg: float = Field(default=20.0, gt=0.0, le=90.0)
    face_clearance_m: float | None = Field(
        default=None,
        ge=0.0,
        le=0.15,
        description=(
            "the tool point stands at least this far in front of the target's face that the"
            " approach runs into (the tool backs off along the approach): the reach of the"
            " pre-shaped fingertips beyond the tool point plus a margin [m]"
        ),
    )

    @field_validator("point")
    @classmethod
    def _point_in_box(cls, v: Vec3) -> Vec3:
        if any(abs(x) > 1.0 for x in v):
            raise ValueError("point is in fractions of the box extents; each value in [-1, 1]")
        return v

    @field_validator("approach")
    @classmethod
    def _approach_unit(cls, v: Vec3) -> Vec3:
        return _unit(v, "approach")

    @field_validator("closing")
    @classmethod
    def _closing_unit(cls, v: Vec3) -> Vec3:
        return _unit(v, "closing")

    @model_validator(mode="after")
    def _not_parallel(self) -> GraspSpec:
        dot = abs(float(np.dot(self.approach, self.closing)))
        if dot > 0.95:
            raise ValueError("closing must not be parallel to approach")
        return self


class HandleSpec(StrictModel):
    """Grasp a handle on the target's outer face when one is detected there.

    A handle is a part of one of ``classes`` whose centre lies within
    ``max_face_distance_m`` of the target's +z face plane (or of one of ``faces``, nearest
    it) and inside that face grown by ``face_margin_m``; the highest-scoring such handle is
    used with ``grasp``.
    """

    classes: tuple[str, ...] = ("line_fixed_handle", "round_fixed_handle")
    max_face_distance_m: float = Field(default=0.06, gt=0.0, le=0.3)
    face_margin_m: float = Field(default=0.02, ge=0.0, le=0.2)
    faces: tuple[Literal["+x", "-x", "+y", "-y", "+z", "-z"], ...] | None = Field(
        default=None,
        description=(
            "the target's faces a handle may stand on (its centre nearest that face, within"
            " max_face_distance_m of its plane and inside it grown by face_margin_m), e.g. a"
            " lid's top and front edge; null: the +z face"
        ),
    )
    grasp: GraspSpec
    required_in_sim: bool = Field(
        default=False,
        description=(
            "the built-in simulated scenes keep only targets carrying such a handle (the"
            " kinematic and the physics world alike): the task's own grasp cannot act on the"
            " sim's targets without one (a flush lid's edge leaves the fingers no room)"
        ),
    )

    @field_validator("classes")
    @classmethod
    def _classes(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(_class_name(name) for name in v)


class MotionSpec(StrictModel):
    """The motion once grasped.

    ``line``: along ``axis`` (``joint`` = the class's joint axis, else a vector in the target
    frame) by ``distance_m``. ``arc``: about the class's joint line by ``angle_deg``; the sign
    follows ``direction``: ``positive`` (right-hand rule about the joint axis: opening for
    hinges), ``negative``, or ``up`` (the sign that first raises the grasp point).
    """

    type: Literal["line", "arc"]
    axis: Literal["joint"] | Vec3 = "joint"
    distance_m: float | None = Field(default=None, gt=0.0, le=0.6)
    angle_deg: float | None = Field(default=None, gt=0.0, le=180.0)
    direction: Literal["positive", "negative", "up"] = "positive"

    @field_validator("axis")
    @classmethod
    def _axis(cls, v):
        return v if v == "joint" else _unit(v, "axis")

    @model_validator(mode="after")
    def _complete(self) -> MotionSpec:
        if self.type == "line":
            if self.distance_m is None:
                raise ValueError("a line motion needs distance_m")
            if self.angle_deg is not None:
                raise ValueError("a line motion takes distance_m, not angle_deg")
        else:
            if self.angle_deg is None:
                raise ValueError("an arc motion needs angle_deg")
            if self.distance_m is not None:
                raise ValueError("an arc motion takes angle_deg, not distance_m")
            if self.axis != "joint":
                raise ValueError("an arc turns about the class's joint line: axis must be 'joint'")
        return self


class GripperSpec(StrictModel):
    """Gripper commands: before the approach, at the grasp, after the motion."""

    before_approach: Literal["open", "close"] = "open"
    at_grasp: Literal["close", "none"] = "close"
    release: bool = True
    preshape: float | None = Field(default=None, ge=0.0, lt=1.0)
    """Closure (0 open .. 1 closed) an ``open`` goes to, before the approach and at the
    release, instead of fully open: the hand's pre-shape, a span that clears the part and
    stays inside the planner's finger cylinder (``None``: fully open)."""
    hold_fingers: int = Field(default=1, ge=1, le=3)
    """On an arm whose fingers report where they stopped: the fingers that must stop on the
    part (short of fully closed) for the grasp to hold it; fewer, and the hand closed on
    nothing it can use (1 for a pull or a lift, which the motion draws onto a cage of
    fingers; 2 for a twist, which needs fingers opposed)."""
    recentre_m: float = Field(default=0.0, ge=0.0, le=0.02)
    """Three-finger hand: when one of the two fingers on the palm's far side (2 or 3) closed
    past the part while the other two stopped on it, the part lies toward the other one: let
    go, move the grasp this far that way and grasp again; at most twice per part, half as far
    back the second time when the first overshot [m] (0: never)."""


class SpeedSpec(StrictModel):
    """Speeds: the tool-speed cap of contact motions and the share of the joint limits."""

    contact_tool_speed_mps: float = Field(default=0.05, gt=0.0, le=0.25)
    velocity_scale: float = Field(default=0.8, gt=0.0, le=1.0)
    acceleration_scale: float = Field(default=0.8, gt=0.0, le=1.0)


class TaskSpec(StrictModel):
    """One task file."""

    name: str
    description: str = ""
    target_class: str
    grasp: GraspSpec
    handle: HandleSpec | None = None
    pre_grasp_m: float = Field(default=0.10, gt=0.0, le=0.4)
    motion: MotionSpec
    gripper: GripperSpec = GripperSpec()
    retreat_m: float = Field(default=0.10, gt=0.0, le=0.4)
    speeds: SpeedSpec = SpeedSpec()

    @field_validator("target_class")
    @classmethod
    def _target_class(cls, v: str) -> str:
        return _class_name(v)


def load_task(name_or_path: str | Path, tasks_dir: str | Path | None = None) -> TaskSpec:
    """Load ``tasks/<name>.yaml`` (search order of :func:`yoeo_robot.config.resolve_dir`) or
    a YAML path. Raises :class:`~yoeo_robot.errors.ConfigError` listing the known tasks for
    an unknown name, or naming file:line:col for an invalid file."""
    path = find_config_file("tasks", str(name_or_path), tasks_dir)
    return load_yaml_model(path, TaskSpec)


def known_tasks(tasks_dir: str | Path | None = None) -> list[str]:
    """Names of the task files in the tasks folder."""
    return [p.stem for p in list_config_files("tasks", tasks_dir)]
