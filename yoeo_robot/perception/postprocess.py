"""From the network's per-point outputs to part estimates: clustering, then RANSAC-Umeyama.

Inputs are per point (camera frame, metres): the observed point, the predicted class and its
confidence, the predicted offset to the part's box centre and the predicted NPCS coordinate.
Each class's offset-shifted points are clustered into instances (:mod:`.cluster`), and each
instance's NPCS coordinates are aligned to its points by a robust similarity (:mod:`.align`),
giving ``R``, ``t`` and ``scale`` with ``p = R @ (npcs * scale) + t``. The NPCS origin is the
box centre (scene-format spec), so ``t`` is the box centre even when one side of the part is
seen. The extents are twice a high quantile of the inlier points in the box frame (exact on
every axis whose outer face is seen, and not grown by the NPCS noise); a door or drawer seen
from one side takes its face's own half depth (a lid does not: ``FACE_SIDE_CLASSES``). The
part's fitters (:mod:`yoeo_robot.partfit`) then read its box again from the faces its points
show. For symmetric classes the pose is
whichever member of the symmetry set the NPCS prediction encodes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydantic import Field, field_validator

from yoeo_robot.config import StrictModel
from yoeo_robot.errors import InputError
from yoeo_robot.geometry import box_half_extents
from yoeo_robot.partfit.mounted import split_on_face
from yoeo_robot.partfit.protocol import FitContext
from yoeo_robot.partfit.registry import (
    DRAWER_DEPTH_RATIO,
    FACE_CLASSES,
    FACE_SIDE_CLASSES,
    PANEL_CLASSES,
    SIDE_CLASSES,
    camera_fitters,
    fit_with,
    side_fitter,
)
from yoeo_robot.parts import CLASS_IDS, CLASS_NAMES, PartEstimate
from yoeo_robot.perception.align import ransac_umeyama
from yoeo_robot.perception.cluster import Cluster, ClusterParams, cluster_by_class
from yoeo_robot.segmentation.cluster import euclidean_clusters

__all__ = [
    "DEFAULT_CLASS_PARAMS",
    "SMALL_PART_CLASSES",
    "PartClassParams",
    "PostprocessConfig",
    "PostprocessResult",
    "PostprocessTimings",
    "parts_from_predictions",
    "run_postprocess",
]


class PartClassParams(StrictModel):
    """Clustering and alignment parameters of one part class (metric units)."""

    radius_m: float = Field(gt=0, description="Clustering radius of the shifted points [m].")
    min_points: int = Field(ge=3, description="Smallest instance kept [points].")
    core_points: int = Field(
        default=5, ge=1, description="Points within radius_m needed to seed a cluster."
    )
    inlier_threshold_m: float = Field(
        gt=0, description="RANSAC inlier distance between fitted and observed point [m]."
    )


def _params(radius_m: float, min_points: int, core: int, inlier_m: float) -> PartClassParams:
    return PartClassParams(
        radius_m=radius_m, min_points=min_points, core_points=core, inlier_threshold_m=inlier_m
    )


# Small parts keep small sizes and thresholds, but their votes spread as far as a door's under
# dense inference, so their clustering radius is a door's too; core_points is half of
# min_points, so that a trail of confused votes along the seam of two drawers does not join
# their clusters. A bucket handle's votes spread along its arch (its box centre is in the air
# under the apex): its radius is a door's. Chosen on the validation split of the shipped
# model's data; the figures are in docs/perception-history.md.
DEFAULT_CLASS_PARAMS: dict[str, PartClassParams] = {
    "line_fixed_handle": _params(0.030, 10, 5, 0.012),
    "round_fixed_handle": _params(0.030, 5, 3, 0.008),
    "slider_button": _params(0.030, 5, 3, 0.008),
    "hinge_door": _params(0.040, 40, 20, 0.040),
    "slider_drawer": _params(0.030, 30, 15, 0.030),
    "slider_lid": _params(0.030, 30, 15, 0.030),
    "hinge_lid": _params(0.040, 40, 20, 0.040),
    "hinge_knob": _params(0.030, 5, 3, 0.008),
    "hinge_handle": _params(0.040, 10, 5, 0.016),
}


SMALL_PART_CLASSES = frozenset({*FACE_CLASSES, "hinge_handle"})
"""Classes whose point counts grow by half as much in :meth:`PostprocessConfig.for_density`."""


class PostprocessConfig(StrictModel):
    """Every knob of the post-processing; the defaults suit objects seen from 0.5-1.5 m."""

    classes: dict[str, PartClassParams] = Field(
        default_factory=dict,
        description="Per-class overrides by class name; classes not given use the defaults.",
    )
    min_score: float = Field(
        default=0.0, ge=0.0, le=1.0, description="Points with a lower class score are ignored."
    )
    ransac_hypotheses: int = Field(default=128, ge=1, description="Minimal samples per part.")
    ransac_sample_size: int = Field(default=4, ge=3, description="Pairs per minimal sample.")
    ransac_max_score_points: int = Field(
        default=512, ge=16, description="Pairs used to score hypotheses (random subset)."
    )
    ransac_refine_iterations: int = Field(default=2, ge=0, description="Refits on the inliers.")
    min_inlier_ratio: float = Field(
        default=0.1, ge=0.0, le=1.0, description="Instances with fewer inliers are dropped."
    )
    extent_quantile: float = Field(
        default=0.99,
        gt=0.5,
        le=1.0,
        description="Quantile of |box-frame point| taken as the half extent.",
    )
    face_side_fraction: float | None = Field(
        default=0.9,
        gt=0.5,
        le=1.0,
        description="When this fraction of a face_side_classes panel's inlier points lie on "
        "one side of its centre along z, its half extent along z is their median distance (the "
        "face they show), not the extent_quantile; null: the quantile always.",
    )
    face_side_classes: list[str] = Field(
        default_factory=lambda: list(FACE_SIDE_CLASSES),
        description="The panel_classes whose z extent follows face_side_fraction; the others "
        "take the extent_quantile ([] for none).",
    )
    face_classes: list[str] = Field(
        default_factory=lambda: list(FACE_CLASSES),
        description="Classes whose z axis, centre and extents are re-read from the face they "
        "stand on (yoeo_robot.partfit.mounted); [] keeps the alignment's pose.",
    )
    split_classes: list[str] = Field(
        default_factory=lambda: ["hinge_knob"],
        description="Classes whose instance is split into one part per blob of its points "
        "standing off the face it is mounted on (a row of knobs clustered as one; "
        "yoeo_robot.partfit.mounted.split_on_face), before their box is read from that "
        "face; [] splits none.",
    )
    panel_classes: list[str] = Field(
        default_factory=lambda: list(PANEL_CLASSES),
        description="Classes whose z axis is turned onto the normal of their own main face, "
        "their x onto its outline and their centre onto its span where it is seen whole, "
        "and whose z extent follows face_side_fraction (yoeo_robot.partfit.panels); [] "
        "keeps the alignment's pose and extents.",
    )
    drawer_depth_ratio: float | None = Field(
        default=DRAWER_DEPTH_RATIO,
        gt=0.0,
        description="A drawer's (a panel_classes drawer's) depth becomes the geometric mean of "
        "its aligned depth and this ratio times the object's extent behind its front "
        "(yoeo_robot.partfit.drawer.depth_from_body); null keeps the aligned depth.",
    )
    side_classes: list[str] = Field(
        default_factory=lambda: list(SIDE_CLASSES),
        description="Classes whose outer face and hinge edge are read from the object's "
        "other points and the handles on them, after the other fits: the frame turned "
        "180 deg when that evidence is strong (yoeo_robot.partfit.door_sides); [] keeps "
        "the network's sides.",
    )
    seed: int = Field(default=0, description="Seed of the RANSAC sampling (deterministic).")

    @field_validator(
        "classes",
        "face_classes",
        "split_classes",
        "panel_classes",
        "face_side_classes",
        "side_classes",
    )
    @classmethod
    def _known_classes(cls, value):
        unknown = sorted(set(value) - set(DEFAULT_CLASS_PARAMS))
        if unknown:
            raise ValueError(
                f"unknown part class(es) {unknown} (valid: {', '.join(DEFAULT_CLASS_PARAMS)})"
            )
        return value

    def class_params(self, class_id: int) -> PartClassParams:
        """The parameters of a class id (override if given, else the default)."""
        name = CLASS_NAMES[int(class_id)]
        return self.classes.get(name, DEFAULT_CLASS_PARAMS[name])

    def for_density(self, ratio: float) -> PostprocessConfig:
        """This configuration for clouds ``ratio`` times as dense as the network's input.

        The point counts (``min_points``, ``core_points``) are counts at the density the
        network sees. When every point of a larger cloud has gone through the network
        (dense inference, :class:`~yoeo_robot.perception.estimator.Estimator`), the
        post-processing sees ``ratio`` times as many points on each part. The counts then grow
        by ``ratio / 2`` for doors, drawers and lids and by ``ratio / 4`` for the small parts
        (:data:`SMALL_PART_CLASSES`), never below the counts given: a drawer's votes spread
        more than its points grow, and a small part's few points would fall under its minimum
        (factors chosen on ``synth_v1/val``, see docs/perception-history.md).
        """
        if ratio <= 1.0:
            return self
        classes = {}
        for class_id in range(1, len(CLASS_NAMES)):
            name = CLASS_NAMES[class_id]
            p = self.class_params(class_id)
            grow = max(1.0, ratio / (4.0 if name in SMALL_PART_CLASSES else 2.0))
            classes[name] = p.model_copy(
                update={
                    "min_points": max(3, round(p.min_points * grow)),
                    "core_points": max(1, round(p.core_points * grow)),
                }
            )
        return self.model_copy(update={"classes": classes})

    def cluster_params(self, class_id: int) -> ClusterParams:
        p = self.class_params(class_id)
        return ClusterParams(
            radius_m=p.radius_m, min_points=p.min_points, core_points=p.core_points
        )


@dataclass(frozen=True)
class PostprocessTimings:
    """Wall-clock time of each stage [s]."""

    cluster_s: float
    align_s: float

    @property
    def total_s(self) -> float:
        return self.cluster_s + self.align_s


@dataclass(frozen=True)
class PostprocessResult:
    """Parts (highest score first), the clusters they came from, and stage timings."""

    parts: list[PartEstimate]
    timings: PostprocessTimings
    clusters: list[Cluster] = field(default_factory=list)
    dropped: int = 0
    """Clusters whose alignment had too few inliers."""


def _check_inputs(
    points: np.ndarray,
    sem_label: np.ndarray,
    sem_score: np.ndarray,
    offsets: np.ndarray,
    npcs: np.ndarray,
) -> None:
    n = len(points)
    expected = {"points": (n, 3), "offsets": (n, 3), "npcs": (n, 3)}
    for key, arr in (("points", points), ("offsets", offsets), ("npcs", npcs)):
        if arr.shape != expected[key]:
            raise InputError(f"expected shape {expected[key]}, got {arr.shape}", key=key)
        if not np.all(np.isfinite(arr)):
            raise InputError("contains NaN or infinite values", key=key)
    for key, arr in (("sem_label", sem_label), ("sem_score", sem_score)):
        if arr.shape != (n,):
            raise InputError(f"expected shape ({n},), got {arr.shape}", key=key)
    unknown = sorted(set(np.unique(sem_label).tolist()) - set(CLASS_NAMES))
    if unknown:
        raise InputError(f"unknown class id(s) {unknown} (valid 0-9)", key="sem_label")


def split_before_alignment(
    points: np.ndarray,
    sem_label: np.ndarray,
    class_id: int,
    index: np.ndarray,
    seed: int,
    *,
    min_points: int = 5,
    link_m: float = 0.02,
) -> list[np.ndarray]:
    """The point indices of each blob standing off the face a cluster's points stand on
    (:func:`~yoeo_robot.partfit.mounted.split_on_face` on the cluster's box), or ``[]``.

    For a cluster whose NPCS no single box fits: a row of knobs clustered as one (their votes
    chain along the row) aligns to none of them, so it is split first and each blob aligned
    on its own. The blobs are the cluster's own points chained within ``link_m`` when they
    fall apart so; else those standing off the face (the face of a row that spans an oven's
    front is often the door below it, not the panel the knobs stand on)."""
    index = np.asarray(index)
    own = points[index]
    chained = euclidean_clusters(own, radius_m=link_m, voxel_m=0.0, min_points=min_points)
    if chained.max(initial=-1) >= 1:
        return [index[chained == k] for k in range(int(chained.max()) + 1)]
    lo, hi = own.min(axis=0), own.max(axis=0)
    box = PartEstimate(
        class_id=int(class_id),
        score=0.0,
        R=np.eye(3),
        t=(lo + hi) / 2.0,
        scale=float(np.linalg.norm(hi - lo)),
        extents=hi - lo,
        point_index=np.asarray(index),
    )
    pieces = split_on_face(box, points, sem_label, np.random.default_rng([seed, 7]))
    if len(pieces) < 2:
        return []
    return [np.asarray(p.point_index) for p in pieces]


def run_postprocess(
    points: np.ndarray,
    sem_label: np.ndarray,
    sem_score: np.ndarray,
    offsets: np.ndarray,
    npcs: np.ndarray,
    config: PostprocessConfig | None = None,
) -> PostprocessResult:
    """Parts from per-point predictions, with the clusters and the time of each stage.

    Args:
        points: (N,3) observed points, camera frame [m].
        sem_label: (N,) predicted class ids (0 = not a part).
        sem_score: (N,) confidence of the predicted class, in [0, 1].
        offsets: (N,3) predicted vector from each point to its part's box centre [m].
        npcs: (N,3) predicted NPCS coordinates in [-0.5, 0.5].
        config: parameters; the defaults when None.

    A part's score is the mean class score of its points times its RANSAC inlier ratio.
    Parts of ``config.face_classes`` then take their rotation from the face they stand on,
    and those of ``config.panel_classes`` their z axis from their own main face; a drawer
    then joins its depth with the object's extent behind its front
    (:mod:`yoeo_robot.partfit`, fitters by class from :mod:`yoeo_robot.partfit.registry`).
    Last, the doors of ``config.side_classes`` take their outer face and hinge edge from
    the object's other points and the handles found on them
    (:mod:`yoeo_robot.partfit.door_sides`).
    """
    config = config or PostprocessConfig()
    points = np.asarray(points, dtype=float)
    offsets = np.asarray(offsets, dtype=float)
    npcs = np.asarray(npcs, dtype=float)
    sem_label = np.asarray(sem_label).astype(np.int64, copy=False)
    sem_score = np.asarray(sem_score, dtype=float)
    _check_inputs(points, sem_label, sem_score, offsets, npcs)

    start = time.perf_counter()
    clusters = cluster_by_class(
        points,
        offsets,
        sem_label,
        config.cluster_params,
        sem_score=sem_score,
        min_score=config.min_score,
    )
    clustered = time.perf_counter()

    parts: list[PartEstimate] = []
    dropped = 0
    # (seed number, class id, point indices, whether a failed alignment may split it)
    queue = [(number, c.class_id, c.index, True) for number, c in enumerate(clusters)]
    while queue:
        number, class_id, idx, may_split = queue.pop(0)
        params = config.class_params(class_id)
        fit = ransac_umeyama(
            npcs[idx],
            points[idx],
            threshold_m=params.inlier_threshold_m,
            num_hypotheses=config.ransac_hypotheses,
            sample_size=config.ransac_sample_size,
            max_score_points=config.ransac_max_score_points,
            refine_iterations=config.ransac_refine_iterations,
            seed=config.seed + number,
        )
        if fit.num_inliers < 3 or fit.inlier_ratio < config.min_inlier_ratio or fit.scale <= 0:
            pieces = (
                split_before_alignment(
                    points,
                    sem_label,
                    class_id,
                    idx,
                    config.seed + number,
                    min_points=params.min_points,
                )
                if may_split and CLASS_NAMES[int(class_id)] in config.split_classes
                else []
            )
            if len(pieces) < 2:
                dropped += 1
                continue
            # a row of knobs clustered as one: no single box fits their NPCS, each blob's does
            queue += [(number, class_id, piece, False) for piece in pieces]
            continue
        in_box = (points[idx][fit.inlier_mask] - fit.t) @ fit.R
        name = CLASS_NAMES[int(class_id)]
        faced = name in config.panel_classes and name in config.face_side_classes
        one_sided = config.face_side_fraction if faced else None
        half = box_half_extents(in_box, config.extent_quantile, one_sided)
        part = PartEstimate(
            class_id=class_id,
            score=float(np.mean(sem_score[idx]) * fit.inlier_ratio),
            R=fit.R,
            t=fit.t,
            scale=fit.scale,
            extents=2.0 * half,
            point_index=idx,
        )
        part = part.with_prior_joint()
        fitters = camera_fitters(name, config)
        if fitters:
            context = FitContext(
                "camera", points, labels=sem_label, npcs=npcs, seed=(config.seed, number)
            )
            fitted, _ = fit_with(fitters, part, context)
            parts += fitted
        else:
            parts.append(part)
    if config.side_classes:
        sided = [CLASS_IDS[name] for name in config.side_classes]
        parts, _ = side_fitter()(parts, points, sem_label, sided)
    aligned = time.perf_counter()
    parts.sort(key=lambda p: -p.score)
    return PostprocessResult(
        parts=parts,
        timings=PostprocessTimings(cluster_s=clustered - start, align_s=aligned - clustered),
        clusters=clusters,
        dropped=dropped,
    )


def parts_from_predictions(
    points: np.ndarray,
    sem_label: np.ndarray,
    sem_score: np.ndarray,
    offsets: np.ndarray,
    npcs: np.ndarray,
    config: PostprocessConfig | None = None,
    timings: dict[str, float] | None = None,
) -> list[PartEstimate]:
    """Parts from per-point predictions (see :func:`run_postprocess` for the arguments).

    When ``timings`` is a dict, it receives ``cluster_s`` and ``align_s`` [s].
    """
    result = run_postprocess(points, sem_label, sem_score, offsets, npcs, config)
    if timings is not None:
        timings["cluster_s"] = result.timings.cluster_s
        timings["align_s"] = result.timings.align_s
    return result.parts
