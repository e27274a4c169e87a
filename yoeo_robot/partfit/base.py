"""The run's base-frame stage: each part snapped onto its own points, then the parts found
after the network, and the parts those points contradict demoted.

For each part the class's fitter (:mod:`.registry`) snaps the faces the task grasps onto
the part's own points. A snapped drawer's handle is then looked for standing off its front
(:func:`~.drawer.panel_handle`), a bucket handle's arch, standing or folded flat, is fitted
to the object's labelled points (:func:`~.arch.fit_arch`), and, the last resort for when
the network's drawers fail, a drawer's front is fitted to the points labelled drawer
(:func:`~.drawer.fit_front`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from yoeo_robot.geometry import transform_points
from yoeo_robot.partfit.arch import fit_arch
from yoeo_robot.partfit.drawer import fit_front, panel_handle
from yoeo_robot.partfit.geometry import facing_direction
from yoeo_robot.partfit.lid import lid_handles
from yoeo_robot.partfit.protocol import FitContext, Refinement, unchanged
from yoeo_robot.partfit.registry import FIXED_HANDLES, HANDLE_BEARING, base_fitter, no_face
from yoeo_robot.parts import CLASS_IDS, PartEstimate

if TYPE_CHECKING:
    from yoeo_robot.capture.base import Capture
    from yoeo_robot.segmentation.base import Segmentation

__all__ = [
    "ARCH_LABELS",
    "BaseStageConfig",
    "demote_drawers_on_doors",
    "demote_long_knobs",
    "demote_unsnapped_handles",
    "footprint_elongation",
    "labelled_points",
    "object_labels",
    "refine_in_base",
    "refine_part",
]

UP = np.array([0.0, 0.0, 1.0])
ARCH_LABELS = ("hinge_handle", "hinge_lid")
"""The classes whose points the bucket-handle arch fit takes for the handle's (with those
standing above the rim): the network often takes a handle leaning toward the camera over the
rim for a lid. The fit itself decides which lie on the arch."""


@dataclass(frozen=True)
class BaseStageConfig:
    """The scores of the parts found after the network and of those their points contradict."""

    front_fit_score: float = 0.5
    """A front fitted to the drawer points scores this share of the best network drawer's
    (1.0 when none): it is planned on after every network drawer."""
    unsnapped_handle_score: float = 0.25
    """A fixed handle its own points contradict keeps this share of its score, so that a
    trusted handle is pulled first."""
    door_share: float = 0.5
    """A drawer with this share of its points on the face of a door scoring higher is part
    of that door (an oven door's strip the network took for a drawer) ..."""
    door_face_margin_m: tuple[float, float] = (0.02, 0.03)
    """... on its face: inside the door's box grown by these in its plane and across it [m] ..."""
    on_door_score: float = 0.25
    """... and keeps this share of its score."""
    knob_elongation: float = 2.5
    """A knob whose own points, seen along its axis, spread this many times farther one way
    than across (a bar or a door's edge the network took for a knob; a knob is round) ..."""
    long_knob_score: float = 0.25
    """... keeps this share of its score, so that a round knob is turned first."""


def refine_part(
    part: PartEstimate,
    points: np.ndarray,
    *,
    up: np.ndarray | None = None,
    front: np.ndarray | None = None,
    context: np.ndarray | None = None,
) -> tuple[PartEstimate, Refinement]:
    """The part with its box turned and moved onto ``points`` (M,3), its own observed points
    (same frame as the part; ``up`` the world's up in it, ``front`` the horizontal direction
    the object faces, toward the arm and the camera), and what was done. ``context`` are the
    whole object's points (a lid's outline is read from those in the plane of its top)."""
    fitter = base_fitter(part.class_id)
    if fitter is None:
        return part, no_face(part)
    own = np.asarray(points, dtype=float)
    fit = fitter(part, FitContext("base", context, own=own, up=up, front=front))
    return fit.parts[0], fit.note


def refine_in_base(
    capture: Capture,
    parts_base: list[PartEstimate],
    base_T_camera: np.ndarray,
    object_index: np.ndarray,
    labelled: tuple[np.ndarray, np.ndarray] | None = None,
    front_index: np.ndarray | None = None,
    config: BaseStageConfig = BaseStageConfig(),
) -> tuple[list[PartEstimate], list[Refinement]]:
    """Snap each part's grasped faces onto its own points; then add a snapped drawer's handle
    standing off its front, a bucket handle's arch fitted to the object's points with their
    labels (``labelled``: the indices into the capture of the object's points the network
    saw, and its label of each: those labelled as one of :data:`ARCH_LABELS` or standing
    above the rim of the body, those labelled as no part), and a drawer's front fitted to
    those labelled drawer (``front_index``) with the handle standing off it."""
    points = [
        None
        if p.point_index is None
        else transform_points(base_T_camera, capture.points[p.point_index])
        for p in parts_base
    ]
    context = transform_points(base_T_camera, capture.points[object_index])
    camera = base_T_camera[:3, 3]
    refined, notes = [], []
    for part, pts in zip(parts_base, points, strict=True):
        if pts is None:
            got, note = part, unchanged("no points")
        else:
            front = facing_direction(np.asarray(part.t), camera)
            got, note = refine_part(part, pts, up=UP.copy(), front=front, context=context)
        refined.append(got)
        notes.append(note)
    refined = demote_unsnapped_handles(refined, notes, config)
    refined = demote_drawers_on_doors(refined, notes, points, config)
    refined = demote_long_knobs(refined, points, config)
    added: list[PartEstimate] = []
    added_notes: list[Refinement] = []

    def add(part: PartEstimate, reason: str, found_by: str) -> int:
        """Append a part found after the network; its index among all the parts."""
        added.append(part)
        added_notes.append(Refinement(np.zeros(3), True, reason, found_by=found_by))
        return len(refined) + len(added) - 1

    def best_score(class_name: str) -> float:
        """The best network score of the class (1.0 when the network found none)."""
        wanted = CLASS_IDS[class_name]
        return max((float(p.score) for p in parts_base if int(p.class_id) == wanted), default=1.0)

    def add_handle_off(panel: PartEstimate, index: int) -> None:
        handle = panel_handle(panel, context)
        if handle is not None:
            add(handle, f"found standing off the front of part {index}", "drawer front")

    for i, (part, note) in enumerate(zip(refined, notes, strict=True)):
        if int(part.class_id) in HANDLE_BEARING and note.applied:
            add_handle_off(part, i)
        if int(part.class_id) == CLASS_IDS["hinge_lid"] and note.applied:
            for face, handle in lid_handles(part, context, UP):
                add(handle, f"found standing off the {face} of part {i}", f"lid {face}")
    if labelled is not None and len(labelled[0]):
        seen, labels = np.asarray(labelled[0]), np.asarray(labelled[1])
        fit = fit_arch(
            transform_points(base_T_camera, capture.points[seen]),
            np.isin(labels, [CLASS_IDS[n] for n in ARCH_LABELS]),
            labels == CLASS_IDS["background"],
            score=best_score("hinge_handle"),
            camera=camera,
        )
        if fit.part is not None:
            shape = "folded arch" if fit.folded else "arch"
            add(
                replace(fit.part, point_index=seen[fit.inliers]),
                f"{shape} fitted to {fit.on_curve} of the object's {len(seen)} points",
                "arch fit",
            )
    if front_index is not None and len(front_index):
        front_index = np.asarray(front_index)
        own = transform_points(base_T_camera, capture.points[front_index])
        fit = fit_front(
            own,
            context,
            UP.copy(),
            facing_direction(np.median(own, axis=0), camera),
            score=config.front_fit_score * best_score("slider_drawer"),
        )
        if fit.part is not None:
            drawer = replace(fit.part, point_index=front_index[fit.patch])
            at = add(
                drawer,
                f"front fitted to {len(fit.patch)} of the {len(front_index)} points "
                "labelled drawer",
                "front fit",
            )
            add_handle_off(drawer, at)
    return refined + added, notes + added_notes


def demote_unsnapped_handles(
    parts: list[PartEstimate], notes: list[Refinement], config: BaseStageConfig = BaseStageConfig()
) -> list[PartEstimate]:
    """The parts with every fixed handle whose box its own points contradicted (its
    refinement not applied) down to ``unsnapped_handle_score`` of its score: a handle found
    standing off a drawer's front (half the drawer's score) is the better one to pull."""
    return [
        replace(part, score=config.unsnapped_handle_score * float(part.score))
        if int(part.class_id) in FIXED_HANDLES and not note.applied
        else part
        for part, note in zip(parts, notes, strict=True)
    ]


def demote_drawers_on_doors(
    parts: list[PartEstimate],
    notes: list[Refinement],
    points: list[np.ndarray | None],
    config: BaseStageConfig = BaseStageConfig(),
) -> list[PartEstimate]:
    """The parts with every drawer whose own points (``points``, base frame) lie mostly on the
    face of a snapped door that scores higher down to ``on_door_score`` of its score: the
    network often takes a strip of an oven's door for a drawer, and the handle found standing
    off that "drawer" is the door's."""
    drawer, door = CLASS_IDS["slider_drawer"], CLASS_IDS["hinge_door"]
    doors = [p for p, n in zip(parts, notes, strict=True) if int(p.class_id) == door and n.applied]
    if not doors:
        return parts
    plane_m, across_m = config.door_face_margin_m
    grow = np.array([plane_m, plane_m, across_m])
    out = []
    for part, pts in zip(parts, points, strict=True):
        if int(part.class_id) == drawer and pts is not None and len(pts):
            for d in doors:
                if float(d.score) <= float(part.score):
                    continue
                local = (np.asarray(pts) - np.asarray(d.t)) @ np.asarray(d.R)
                half = np.asarray(d.extents) / 2.0 + grow
                if np.mean(np.all(np.abs(local) <= half, axis=1)) >= config.door_share:
                    part = replace(part, score=config.on_door_score * float(part.score))
                    break
        out.append(part)
    return out


def footprint_elongation(part: PartEstimate, points: np.ndarray) -> float:
    """How many times farther ``points`` (M,3, the part's frame) spread along their longest
    direction than across it, seen along the part's z (inf when they spread across none)."""
    flat = (np.asarray(points, dtype=float) - np.asarray(part.t)) @ np.asarray(part.R)[:, :2]
    spread = np.linalg.svd(flat - flat.mean(axis=0), compute_uv=False)
    return float(spread[0] / spread[1]) if spread[1] > 0.0 else float("inf")


def demote_long_knobs(
    parts: list[PartEstimate],
    points: list[np.ndarray | None],
    config: BaseStageConfig = BaseStageConfig(),
) -> list[PartEstimate]:
    """The parts with every knob whose own points (``points``, base frame) are elongated
    (:func:`footprint_elongation` over ``knob_elongation``) down to ``long_knob_score`` of its
    score. Chosen on both families' validation splits (network knobs, dense inference):
    above 2.5 lay 2 of 37 true and 2 of 5 false knobs on ``synth_v1/val``, 1 of 6 true and 5
    of 6 false ones on ``evalsets_v1/val`` (docs/physics.md)."""
    knob = CLASS_IDS["hinge_knob"]
    out = []
    for part, pts in zip(parts, points, strict=True):
        if int(part.class_id) == knob and pts is not None and len(pts) >= 3:
            if footprint_elongation(part, pts) > config.knob_elongation:
                part = replace(part, score=config.long_knob_score * float(part.score))
        out.append(part)
    return out


def object_labels(
    view: np.ndarray, sem_label: np.ndarray, segmentation: Segmentation
) -> tuple[np.ndarray, np.ndarray]:
    """(indices into the capture, labels) of the object's points the network saw."""
    view = np.asarray(view)
    on_object = np.isin(view, np.asarray(segmentation.object_index))
    return view[on_object], np.asarray(sem_label)[on_object]


def labelled_points(
    view: np.ndarray,
    sem_label: np.ndarray,
    segmentation: Segmentation,
    names: tuple[str, ...],
) -> np.ndarray:
    """Indices (into the capture) of the object's view points labelled as one of ``names``."""
    seen, labels = object_labels(view, sem_label, segmentation)
    return seen[np.isin(labels, [CLASS_IDS[n] for n in names])]
