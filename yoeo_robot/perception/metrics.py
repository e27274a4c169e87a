"""Part pose metrics of the project's metrics spec, an accumulator over scenes, and ``evaluate``.

Definitions (all in the camera frame, metres and degrees):

- IoU: exact volume of intersection over union of two oriented boxes.
- Matching: per class, predictions in decreasing score order each take the unmatched
  ground-truth part of the same class with the highest IoU, if that IoU >= 0.1. Ground-truth
  parts with no visible point in the evaluated points are ignored.
- R_e: geodesic angle between the rotations minimised over the class's symmetry set; for a
  continuous symmetry about z (``zinf``) it is exactly the angle between the z axes.
  The IoU of a ``zinf`` class uses the predicted box turned about its z axis to the member
  of the symmetry set nearest the ground truth.
- T_e: distance between box centres; S_e: mean over x, y, z of |extent difference|.
- A5 / A10: per class, the share of ground-truth parts with a match within 5 deg and 5 cm
  (10 deg and 10 cm), then averaged over the classes present in the ground truth.
- Recall and precision at IoU 0.1; segmentation mIoU from the per-point confusion matrix
  accumulated over all scenes, averaged over the classes (background included) that occur
  in the ground truth or the prediction.
- Joint axis angle error (revolute and prismatic ground truth with a known axis; the sign
  of the axis is ignored for ``z180`` classes, whose symmetry flips it) and, for revolute
  parts, the axis-line distance: the distance from the point of the true axis nearest the
  true box centre to the predicted axis line.
- Flips, for the classes without symmetry (:data:`FLIP_CLASSES`: doors, drawers, hinge
  lids): ``face_flip`` is the share of matched parts whose predicted z makes more than
  90 deg with the true z (the inner face taken for the outer one); ``edge_flip`` the share,
  among the other matched parts, whose predicted y makes more than 90 deg with the true y
  (the hinge or the front on the wrong edge). Pooled over those classes in ``overall``.

R_e, T_e, S_e, mIoU and the joint errors are means over matched pairs. Percentages are
0-100; a metric with nothing to average is ``None``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from yoeo_robot.errors import InputError, RuntimeFailure
from yoeo_robot.parts import (
    CLASS_NAMES,
    NUM_CLASSES,
    SYMMETRY,
    JointType,
    PartEstimate,
    symmetry_rotations,
)
from yoeo_robot.scene import Scene, read_scene

__all__ = [
    "FLIP_CLASSES",
    "IOU_MATCH_THRESHOLD",
    "EvalReport",
    "MatchRecord",
    "MetricAccumulator",
    "PredictionLike",
    "ScenePrediction",
    "SkippedFile",
    "axis_angle_error_deg",
    "axis_line_distance_m",
    "box_corners",
    "box_intersection_volume",
    "box_iou",
    "evaluate",
    "flips",
    "gt_parts",
    "match_parts",
    "object_view",
    "rotation_error_deg",
    "symmetry_aligned_rotation",
]

IOU_MATCH_THRESHOLD = 0.1
FLIP_CLASSES = frozenset(c for c, kind in SYMMETRY.items() if kind == "none")
"""Classes whose frame has no symmetry, so a reversed face or edge is an error (flips)."""

_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
_EDGES = np.array(
    [(i, j) for i in range(8) for j in range(i + 1, 8) if np.sum(_SIGNS[i] != _SIGNS[j]) == 1]
)


# --------------------------------------------------------------------------- boxes


def box_corners(R: np.ndarray, t: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """The 8 corners (8,3) of the box with centre ``t``, axes ``R`` and ``extents`` [m]."""
    half = 0.5 * np.asarray(extents, dtype=float)
    return (_SIGNS * half) @ np.asarray(R, dtype=float).T + np.asarray(t, dtype=float)


def _clip_edges_to_box(
    corners: np.ndarray, R: np.ndarray, t: np.ndarray, half: np.ndarray, tol: float
) -> np.ndarray:
    """Points where the edges of a box (given by ``corners``) cross the faces of another."""
    local = (corners - t) @ R
    p0 = local[_EDGES[:, 0]]
    d = local[_EDGES[:, 1]] - p0
    found = []
    for axis in range(3):
        moving = np.abs(d[:, axis]) > 1e-15
        for bound in (-half[axis], half[axis]):
            lam = np.full(len(d), -1.0)
            lam[moving] = (bound - p0[moving, axis]) / d[moving, axis]
            ok = (lam >= -1e-12) & (lam <= 1 + 1e-12)
            q = p0[ok] + lam[ok, None] * d[ok]
            found.append(q[np.all(np.abs(q) <= half + tol, axis=1)])
    return np.concatenate(found) @ R.T + t


def _inside(points: np.ndarray, R: np.ndarray, t: np.ndarray, half: np.ndarray, tol: float):
    return np.all(np.abs((points - t) @ R) <= half + tol, axis=1)


def box_intersection_volume(
    R_a: np.ndarray,
    t_a: np.ndarray,
    extents_a: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    extents_b: np.ndarray,
) -> float:
    """Exact intersection volume of two oriented boxes [m^3].

    The intersection is convex; its vertices are the corners of each box inside the other
    and the crossings of each box's edges with the other's faces. Its volume is that of the
    convex hull of those points.
    """
    from scipy.spatial import ConvexHull, QhullError

    R_a, R_b = np.asarray(R_a, float), np.asarray(R_b, float)
    t_a, t_b = np.asarray(t_a, float), np.asarray(t_b, float)
    half_a = 0.5 * np.asarray(extents_a, float)
    half_b = 0.5 * np.asarray(extents_b, float)
    if np.linalg.norm(t_a - t_b) > np.linalg.norm(half_a) + np.linalg.norm(half_b):
        return 0.0
    if np.any(half_a <= 0) or np.any(half_b <= 0):
        return 0.0
    # float32 poses (scene files) are orthonormal to ~1e-7 only
    tol = 1e-6 * max(float(half_a.max()), float(half_b.max()))
    corners_a = box_corners(R_a, t_a, 2 * half_a)
    corners_b = box_corners(R_b, t_b, 2 * half_b)
    pts = np.concatenate(
        [
            corners_a[_inside(corners_a, R_b, t_b, half_b, tol)],
            corners_b[_inside(corners_b, R_a, t_a, half_a, tol)],
            _clip_edges_to_box(corners_a, R_b, t_b, half_b, tol),
            _clip_edges_to_box(corners_b, R_a, t_a, half_a, tol),
        ]
    )
    if len(pts) < 4:
        return 0.0
    try:
        return float(ConvexHull(pts).volume)
    except QhullError:
        return 0.0  # flat or degenerate intersection


def box_iou(
    R_a: np.ndarray,
    t_a: np.ndarray,
    extents_a: np.ndarray,
    R_b: np.ndarray,
    t_b: np.ndarray,
    extents_b: np.ndarray,
) -> float:
    """Exact 3D IoU of two oriented boxes, in [0, 1]."""
    inter = box_intersection_volume(R_a, t_a, extents_a, R_b, t_b, extents_b)
    union = float(np.prod(extents_a)) + float(np.prod(extents_b)) - inter
    return float(np.clip(inter / union, 0.0, 1.0)) if union > 0 else 0.0


# --------------------------------------------------------------------------- pose errors


def _geodesic_rad(M: np.ndarray) -> float:
    """Rotation angle of ``M`` [rad], accurate near 0 (unlike the arccos of the trace)."""
    sin = 0.5 * np.linalg.norm([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]])
    cos = 0.5 * (np.trace(M) - 1.0)
    return float(np.arctan2(sin, cos))


def _vector_angle_rad(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors [rad], accurate near 0 and pi."""
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


def symmetry_aligned_rotation(R_pred: np.ndarray, R_gt: np.ndarray, class_id: int) -> np.ndarray:
    """The member of ``R_pred``'s symmetry set (right-multiplied) nearest to ``R_gt``."""
    R_pred = np.asarray(R_pred, float)
    R_gt = np.asarray(R_gt, float)
    kind = SYMMETRY.get(int(class_id), "none")
    if kind == "zinf":
        M = R_gt.T @ R_pred
        theta = np.arctan2(M[0, 1] - M[1, 0], M[0, 0] + M[1, 1])
        c, s = np.cos(theta), np.sin(theta)
        return R_pred @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    candidates = R_pred @ symmetry_rotations(class_id)
    angles = [_geodesic_rad(R_gt.T @ cand) for cand in candidates]
    return candidates[int(np.argmin(angles))]


def rotation_error_deg(R_pred: np.ndarray, R_gt: np.ndarray, class_id: int) -> float:
    """Geodesic rotation error [deg] minimised over the class's symmetry set.

    ``zinf`` classes: exactly the angle between the two z axes.
    """
    R_pred = np.asarray(R_pred, float)
    R_gt = np.asarray(R_gt, float)
    if SYMMETRY.get(int(class_id), "none") == "zinf":
        return float(np.degrees(_vector_angle_rad(R_pred[:, 2], R_gt[:, 2])))
    aligned = symmetry_aligned_rotation(R_pred, R_gt, class_id)
    return float(np.degrees(_geodesic_rad(R_gt.T @ aligned)))


def axis_angle_error_deg(
    axis_pred: np.ndarray, axis_gt: np.ndarray, *, ignore_sign: bool = False
) -> float:
    """Angle between two joint directions [deg]; with ``ignore_sign``, between the lines."""
    a = np.asarray(axis_pred, float)
    b = np.asarray(axis_gt, float)
    angle = _vector_angle_rad(a, b)
    if ignore_sign:
        angle = min(angle, np.pi - angle)
    return float(np.degrees(angle))


def axis_line_distance_m(
    origin_pred: np.ndarray,
    axis_pred: np.ndarray,
    origin_gt: np.ndarray,
    axis_gt: np.ndarray,
    centre_gt: np.ndarray,
) -> float:
    """Distance [m] from the true axis point nearest the true box centre to the predicted line."""
    a_gt = np.asarray(axis_gt, float) / np.linalg.norm(axis_gt)
    a_pred = np.asarray(axis_pred, float) / np.linalg.norm(axis_pred)
    o_gt = np.asarray(origin_gt, float)
    foot = o_gt + ((np.asarray(centre_gt, float) - o_gt) @ a_gt) * a_gt
    rel = foot - np.asarray(origin_pred, float)
    return float(np.linalg.norm(rel - (rel @ a_pred) * a_pred))


# --------------------------------------------------------------------------- matching


def gt_parts(scene: Scene) -> list[PartEstimate]:
    """The visible ground-truth parts of ``scene`` (``point_index`` = their points).

    A part is visible when at least one of the scene's points carries its instance index.
    """
    counts = np.bincount(scene.instance[scene.instance >= 0], minlength=scene.num_parts)
    return [
        PartEstimate(
            class_id=int(scene.part_class[k]),
            score=1.0,
            R=scene.part_R[k].astype(float),
            t=scene.part_t[k].astype(float),
            scale=float(scene.part_scale[k]),
            extents=scene.part_size[k].astype(float),
            joint_type=int(scene.joint_type[k]),
            joint_axis=scene.joint_axis[k].astype(float),
            joint_origin=scene.joint_origin[k].astype(float),
            point_index=np.flatnonzero(scene.instance == k),
        )
        for k in np.flatnonzero(counts[: scene.num_parts] > 0)
    ]


def _pair_iou(pred: PartEstimate, gt: PartEstimate) -> float:
    R = symmetry_aligned_rotation(pred.R, gt.R, gt.class_id)
    return box_iou(R, pred.t, pred.extents, gt.R, gt.t, gt.extents)


def match_parts(
    predictions: Sequence[PartEstimate],
    ground_truth: Sequence[PartEstimate],
    iou_threshold: float = IOU_MATCH_THRESHOLD,
) -> list[tuple[int, int, float]]:
    """Greedy per-class matching: ``(prediction index, ground-truth index, IoU)`` triples."""
    order = sorted(range(len(predictions)), key=lambda i: -float(predictions[i].score))
    taken: set[int] = set()
    matches = []
    for i in order:
        pred = predictions[i]
        best, best_iou = -1, iou_threshold
        for j, gt in enumerate(ground_truth):
            if j in taken or gt.class_id != pred.class_id:
                continue
            iou = _pair_iou(pred, gt)
            if iou >= best_iou:
                best, best_iou = j, iou
        if best >= 0:
            taken.add(best)
            matches.append((i, best, best_iou))
    return matches


def flips(R_pred: np.ndarray, R_gt: np.ndarray, class_id: int) -> tuple[bool | None, bool | None]:
    """(face flipped, edge flipped) of a matched pair: the predicted z more than 90 deg from
    the true z; else the predicted y more than 90 deg from the true y (None: a face-flipped
    part, whose edge is not judged). (None, None) for a class with a symmetry."""
    if int(class_id) not in FLIP_CLASSES:
        return None, None
    R_pred = np.asarray(R_pred, float)
    R_gt = np.asarray(R_gt, float)
    if float(R_pred[:, 2] @ R_gt[:, 2]) < 0.0:
        return True, None
    return False, bool(float(R_pred[:, 1] @ R_gt[:, 1]) < 0.0)


@dataclass(frozen=True)
class MatchRecord:
    """Errors of one matched pair; the flips are None for classes with a symmetry."""

    class_id: int
    iou: float
    R_e_deg: float
    T_e_m: float
    S_e_m: float
    axis_err_deg: float | None = None
    axis_dist_m: float | None = None
    face_flip: bool | None = None
    edge_flip: bool | None = None


def _score_pair(pred: PartEstimate, gt: PartEstimate, iou: float) -> MatchRecord:
    cls = gt.class_id
    axis_err = axis_dist = None
    gt_axis = gt.joint_axis
    known_axis = gt_axis is not None and np.linalg.norm(gt_axis) > 1e-9
    if gt.joint_type in (JointType.revolute, JointType.prismatic) and known_axis:
        if pred.joint_axis is None or pred.joint_origin is None:
            pred = pred.with_prior_joint()
        if np.linalg.norm(pred.joint_axis) > 1e-9:
            axis_err = axis_angle_error_deg(
                pred.joint_axis, gt_axis, ignore_sign=SYMMETRY.get(cls) == "z180"
            )
            if gt.joint_type == JointType.revolute:
                axis_dist = axis_line_distance_m(
                    pred.joint_origin, pred.joint_axis, gt.joint_origin, gt_axis, gt.t
                )
    face_flip, edge_flip = flips(pred.R, gt.R, cls)
    return MatchRecord(
        class_id=cls,
        iou=iou,
        R_e_deg=rotation_error_deg(pred.R, gt.R, cls),
        T_e_m=float(np.linalg.norm(np.asarray(pred.t, float) - gt.t)),
        S_e_m=float(np.mean(np.abs(np.asarray(pred.extents, float) - gt.extents))),
        axis_err_deg=axis_err,
        axis_dist_m=axis_dist,
        face_flip=face_flip,
        edge_flip=edge_flip,
    )


# --------------------------------------------------------------------------- accumulator


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _percent(num: float, den: float) -> float | None:
    return 100.0 * num / den if den > 0 else None


def _share(flags: Iterable[bool | None]) -> float | None:
    """Percent of True among the flags that are not None (None when there are none)."""
    judged = [f for f in flags if f is not None]
    return _percent(sum(judged), len(judged))


@dataclass
class MetricAccumulator:
    """Accumulates matches and segmentation counts over scenes; see the module docstring."""

    iou_threshold: float = IOU_MATCH_THRESHOLD
    records: list[MatchRecord] = field(default_factory=list)
    n_gt: np.ndarray = field(default_factory=lambda: np.zeros(NUM_CLASSES, np.int64))
    n_pred: np.ndarray = field(default_factory=lambda: np.zeros(NUM_CLASSES, np.int64))
    confusion: np.ndarray = field(
        default_factory=lambda: np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    )
    """Per-point counts, rows = true class, columns = predicted class."""
    n_scenes: int = 0

    def add(
        self, scene: Scene, parts: Sequence[PartEstimate], sem_label: np.ndarray | None = None
    ) -> list[MatchRecord]:
        """Score one scene's predicted parts (and per-point labels, if given).

        ``scene`` holds exactly the evaluated points (see :func:`object_view`); ``sem_label``
        is the predicted class of each of them. Returns the scene's matched pairs.
        """
        truth = gt_parts(scene)
        parts = [p for p in parts if int(p.class_id) != 0]
        for gt in truth:
            self.n_gt[gt.class_id] += 1
        for p in parts:
            self.n_pred[int(p.class_id)] += 1
        new = [
            _score_pair(parts[i], truth[j], iou)
            for i, j, iou in match_parts(parts, truth, self.iou_threshold)
        ]
        self.records.extend(new)
        if sem_label is not None:
            sem_label = np.asarray(sem_label).astype(np.int64)
            if sem_label.shape != (scene.num_points,):
                raise InputError(
                    f"expected ({scene.num_points},) labels, got shape {sem_label.shape}",
                    key="sem_label",
                )
            if sem_label.min(initial=0) < 0 or sem_label.max(initial=0) >= NUM_CLASSES:
                raise InputError(f"class ids outside 0-{NUM_CLASSES - 1}", key="sem_label")
            flat = scene.semantic.astype(np.int64) * NUM_CLASSES + sem_label
            self.confusion += np.bincount(flat, minlength=NUM_CLASSES**2).reshape(
                NUM_CLASSES, NUM_CLASSES
            )
        self.n_scenes += 1
        return new

    def _seg_iou(self) -> np.ndarray:
        inter = np.diag(self.confusion).astype(float)
        union = self.confusion.sum(0) + self.confusion.sum(1) - inter
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(union > 0, inter / union, np.nan)

    def _block(self, records: list[MatchRecord], n_gt: int, n_pred: int) -> dict[str, Any]:
        n_matched = len(records)
        return {
            "R_e_deg": _mean(r.R_e_deg for r in records),
            "T_e_m": _mean(r.T_e_m for r in records),
            "S_e_m": _mean(r.S_e_m for r in records),
            "miou": None if not records else 100.0 * _mean(r.iou for r in records),
            "recall": _percent(n_matched, n_gt),
            "precision": _percent(n_matched, n_pred),
            "axis_err_deg": _mean(r.axis_err_deg for r in records),
            "axis_dist_m": _mean(r.axis_dist_m for r in records),
            "face_flip": _share(r.face_flip for r in records),
            "edge_flip": _share(r.edge_flip for r in records),
            "n_gt": int(n_gt),
            "n_pred": int(n_pred),
            "n_matched": n_matched,
        }

    def summary(self) -> dict[str, Any]:
        """``{"overall": {...}, "per_class": {name: {...}}}``; keys in the module docstring."""
        seg_iou = self._seg_iou()
        has_seg = bool(self.confusion.sum())
        per_class: dict[str, dict[str, Any]] = {}
        a5_by_class, a10_by_class = [], []
        for cls in range(1, NUM_CLASSES):
            n_gt, n_pred = int(self.n_gt[cls]), int(self.n_pred[cls])
            if n_gt == 0 and n_pred == 0:
                continue
            recs = [r for r in self.records if r.class_id == cls]
            block = self._block(recs, n_gt, n_pred)
            hits5 = sum(1 for r in recs if r.R_e_deg <= 5.0 and r.T_e_m <= 0.05)
            hits10 = sum(1 for r in recs if r.R_e_deg <= 10.0 and r.T_e_m <= 0.10)
            block["a5"] = _percent(hits5, n_gt)
            block["a10"] = _percent(hits10, n_gt)
            if n_gt:
                a5_by_class.append(block["a5"])
                a10_by_class.append(block["a10"])
            block["seg_miou"] = (
                100.0 * float(seg_iou[cls]) if has_seg and np.isfinite(seg_iou[cls]) else None
            )
            per_class[CLASS_NAMES[cls]] = block
        overall = self._block(self.records, int(self.n_gt.sum()), int(self.n_pred.sum()))
        overall["a5"] = _mean(a5_by_class)
        overall["a10"] = _mean(a10_by_class)
        finite = seg_iou[np.isfinite(seg_iou)]
        overall["seg_miou"] = 100.0 * float(finite.mean()) if has_seg and finite.size else None
        overall["n_scenes"] = self.n_scenes
        return {"overall": overall, "per_class": per_class}


# --------------------------------------------------------------------------- evaluate


class PredictionLike(Protocol):
    """What a predictor returns: parts in the camera frame and optional per-point labels."""

    parts: list[PartEstimate]
    sem_label: np.ndarray | None


@dataclass(frozen=True)
class ScenePrediction:
    """A plain :class:`PredictionLike`."""

    parts: list[PartEstimate]
    sem_label: np.ndarray | None = None


@dataclass(frozen=True)
class SkippedFile:
    """A scene file that could not be evaluated, and why."""

    path: Path
    error: str


@dataclass(frozen=True)
class EvalReport:
    """The metric summary and which files were evaluated or skipped."""

    summary: dict[str, Any]
    evaluated: list[Path]
    skipped: list[SkippedFile]

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.summary,
            "files": {
                "evaluated": len(self.evaluated),
                "skipped": [{"path": str(s.path), "error": s.error} for s in self.skipped],
            },
        }


def object_view(scene: Scene) -> Scene:
    """The scene restricted to its object points (``object_mask``), or itself without one."""
    if scene.object_mask is None:
        return scene
    return scene.subset(np.flatnonzero(scene.object_mask))


def evaluate(
    files: Iterable[str | Path],
    predict_fn: Callable[[Scene], PredictionLike],
    *,
    limit: int | None = None,
    on_file: Callable[[Path], None] | None = None,
) -> EvalReport:
    """Run ``predict_fn`` on the object points of every scene file and score it.

    ``predict_fn`` receives the scene restricted to its object points (:func:`object_view`)
    and must return parts for those points (camera frame) and optionally one predicted class
    per point. A file that cannot be read or validated (:class:`InputError`) is skipped and
    listed in the report; so is a scene the predictor rejects with an :class:`InputError`.
    Any other error stops the evaluation. ``on_file`` is called after each file.

    Raises :class:`InputError` when no file could be evaluated (listing the first problems).
    """
    paths = [Path(f) for f in files]
    if limit is not None:
        paths = paths[: max(int(limit), 0)]
    if not paths:
        raise InputError("no scene files (.npz) to evaluate", key="data")
    acc = MetricAccumulator()
    evaluated: list[Path] = []
    skipped: list[SkippedFile] = []
    for path in paths:
        try:
            scene = object_view(read_scene(path))
            prediction = predict_fn(scene)
            sem_label = getattr(prediction, "sem_label", None)
            if sem_label is not None and np.shape(sem_label) != (scene.num_points,):
                raise RuntimeFailure(
                    f"{path}: the predictor returned {np.shape(sem_label)} labels for "
                    f"{scene.num_points} points"
                )
            acc.add(scene, list(prediction.parts), sem_label)
            evaluated.append(path)
        except InputError as exc:
            message = exc.one_line()
            if exc.path is None:
                message = f"{path}: {message}"
            skipped.append(SkippedFile(path=path, error=message))
        if on_file is not None:
            on_file(path)
    if not evaluated:
        first = "; ".join(s.error for s in skipped[:3])
        raise InputError(f"none of the {len(paths)} scene file(s) could be evaluated: {first}")
    return EvalReport(summary=acc.summary(), evaluated=evaluated, skipped=skipped)
