"""Segmentation settings and result: the object's points, the table plane and the object box.

Frames: the cloud is in the camera frame; the workspace box, the table height and the
object box are in the robot base frame (z up, the arm's mounting plane at z = 0), reached
through the calibration's ``base_T_camera``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from yoeo_robot.config import StrictModel
from yoeo_robot.planning.collision import ObjectBox, Table
from yoeo_robot.segmentation.plane import Plane

__all__ = [
    "SEGMENTERS",
    "Cluster",
    "Segmentation",
    "SegmentationConfig",
    "WorkspaceBox",
]

SEGMENTERS = ("plane", "text")

Vec3 = tuple[float, float, float]


class WorkspaceBox(StrictModel):
    """Axis-aligned box in the robot base frame [m] where the object is looked for."""

    min_m: Vec3 = (0.25, -0.75, -0.10)
    max_m: Vec3 = (0.95, 0.75, 1.30)

    @model_validator(mode="after")
    def _ordered(self) -> WorkspaceBox:
        for axis, lo, hi in zip("xyz", self.min_m, self.max_m, strict=True):
            if not lo < hi:
                raise ValueError(f"min_m.{axis} ({lo}) must be < max_m.{axis} ({hi})")
        return self

    @property
    def centre(self) -> np.ndarray:
        return (np.asarray(self.min_m) + np.asarray(self.max_m)) / 2.0

    def contains(self, points_base: np.ndarray) -> np.ndarray:
        """Whether points (N,3) in the base frame lie inside the box."""
        p = np.atleast_2d(np.asarray(points_base, dtype=float))
        return np.all((p >= np.asarray(self.min_m)) & (p <= np.asarray(self.max_m)), axis=1)


class SegmentationConfig(StrictModel):
    """How the object is cut out of the view (lengths in metres, angles in degrees)."""

    method: Literal["plane", "text"] = Field(
        default="plane",
        description="plane: RANSAC table plane + clustering; text: text-prompted detector",
    )
    workspace: WorkspaceBox = Field(default_factory=WorkspaceBox)
    voxel_m: float = Field(default=0.004, ge=0.0, le=0.05, description="clustering grid")
    plane_distance_m: float = Field(default=0.008, gt=0.0, le=0.1)
    plane_max_tilt_deg: float = Field(default=15.0, gt=0.0, le=60.0)
    plane_iterations: int = Field(default=256, ge=8, le=10000)
    plane_sample_points: int = Field(default=4000, ge=100, le=200000)
    min_height_m: float = Field(
        default=0.012, ge=0.0, le=0.2, description="object points lie this far above the table"
    )
    min_object_height_m: float = Field(
        default=0.03,
        ge=0.0,
        le=0.5,
        description="a cluster whose top is lower than this above the table is table noise",
    )
    cluster_radius_m: float = Field(default=0.02, gt=0.0, le=0.2)
    merge_margin_m: float = Field(
        default=0.05,
        ge=0.0,
        le=0.3,
        description="clusters over the object's footprint (seen from above) within this join it",
    )
    min_cluster_points: int = Field(default=150, ge=1)
    arm_margin_m: float | None = Field(
        default=0.04,
        ge=0.0,
        le=0.2,
        description="points within this of the arm's collision model (at its measured pose) "
        "are the arm's and join no cluster; None keeps them (see segmentation.self_filter)",
    )
    prompt: str | None = Field(default=None, description="text segmenter: what to look for")
    text_model_dir: str | None = Field(
        default=None, description="text segmenter: folder holding the detector's weights"
    )
    box_threshold: float = Field(default=0.3, gt=0.0, lt=1.0)
    text_threshold: float = Field(default=0.25, gt=0.0, lt=1.0)


@dataclass(frozen=True)
class Cluster:
    """One cluster above the table.

    Attributes:
        label: cluster label (0 = largest).
        points: number of points.
        centre_base: the centre of the object it belongs to, base frame (3,) [m]: the middle
            of its points' extent seen from above (2nd to 98th percentile of x and y of the
            1 cm cells they cover), at their mean height. Not their mean: the faces toward
            the camera hold most of the points, and a deep cabinet's mean sits a quarter of
            its depth in front of it.
        in_workspace: whether that centre lies in the workspace box.
        top_m: height of its highest point above the table [m].
        object_id: the object it belongs to (clusters over one footprint are one object).
        distance_to_centre_m: horizontal distance of that centre to the workspace box's
            centre [m].
    """

    label: int
    points: int
    centre_base: np.ndarray
    in_workspace: bool
    distance_to_centre_m: float
    top_m: float = 0.0
    object_id: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "points": self.points,
            "centre_base_m": np.round(self.centre_base, 4).tolist(),
            "in_workspace": self.in_workspace,
            "distance_to_centre_m": round(self.distance_to_centre_m, 4),
            "top_m": round(self.top_m, 4),
            "object_id": self.object_id,
        }


@dataclass(frozen=True)
class Segmentation:
    """The object cut out of one view.

    Attributes:
        method: ``plane`` or ``text``.
        object_index: indices (M,) of the object's points in the capture's cloud.
        labels: cluster label of every capture point (N,): -2 table plane, -3 below or on
            the table, -1 too small a cluster, 0.. clusters.
        chosen_label: the object's cluster label.
        merged_labels: clusters joined to it (standing over its footprint).
        plane: the table plane (base frame).
        table: the table as the planner sees it (base frame height).
        table_tilt_deg: angle between the table normal and the base frame's z axis.
        object_box: the object's oriented box in the base frame: vertical axis = base z,
            from the table up to the object's top, horizontal sides from the tightest
            rectangle around its points.
        clusters: every cluster found.
        detection: what the text detector found (``text`` method), else None.
        timings_ms: per step [ms].
    """

    method: str
    object_index: np.ndarray
    labels: np.ndarray
    chosen_label: int
    plane: Plane
    table: Table
    table_tilt_deg: float
    object_box: ObjectBox
    clusters: tuple[Cluster, ...]
    detection: dict[str, Any] | None = None
    merged_labels: tuple[int, ...] = ()
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def total_ms(self) -> float:
        return float(sum(self.timings_ms.values()))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (per-point arrays left out)."""
        return {
            "method": self.method,
            "object_points": len(self.object_index),
            "chosen_cluster": self.chosen_label,
            "merged_clusters": list(self.merged_labels),
            "plane": self.plane.to_dict(),
            "table_height_m": float(self.table.height_m),
            "table_tilt_deg": float(self.table_tilt_deg),
            "object_box": self.object_box.to_dict(),
            "clusters": [c.to_dict() for c in self.clusters],
            "detection": self.detection,
            "timings_ms": dict(self.timings_ms),
        }
