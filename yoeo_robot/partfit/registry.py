"""Which fitters read each part class's box again, in the camera and the base frame.

The camera-frame stage (after the network's alignment, every part) and the base-frame stage
(in the run, where a task grasps the part) look the fitters up here by class; nothing else
branches on a part's class to fit it.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from yoeo_robot.partfit.arch import ArchSnap
from yoeo_robot.partfit.door_sides import DoorSides
from yoeo_robot.partfit.drawer import DepthConfig, DepthFromBody, DrawerSnap
from yoeo_robot.partfit.lid import LidSnap
from yoeo_robot.partfit.mounted import FixedHandleSnap, MountConfig, MountOnFace, SplitOnFace
from yoeo_robot.partfit.panels import CentreOnOutline, DoorSnap, SnapToOutline, SquareToFace
from yoeo_robot.partfit.protocol import Fit, FitContext, Fitter, Refinement
from yoeo_robot.parts import CLASS_IDS, CLASS_NAMES, SYMMETRY, PartEstimate

__all__ = [
    "DRAWER_DEPTH_RATIO",
    "FACE_CLASSES",
    "FACE_SIDE_CLASSES",
    "FIXED_HANDLES",
    "HANDLE_BEARING",
    "PANEL_CLASSES",
    "SIDE_CLASSES",
    "CameraOptions",
    "base_fitter",
    "camera_fitters",
    "fit_with",
    "mount_fitter",
    "side_fitter",
]

FACE_CLASSES = ("line_fixed_handle", "round_fixed_handle", "slider_button", "hinge_knob")
"""The classes whose z axis is the outward normal of the face they stand on."""
PANEL_CLASSES = ("hinge_door", "slider_drawer", "hinge_lid")
"""The classes whose z axis is the normal of their own main face."""
FACE_SIDE_CLASSES = ("hinge_door", "slider_drawer")
"""The panels whose z extent is read from the one face their points show (the post-
processing's ``face_side_fraction``). Not lids: on the validation splits (one-face extent
against the 0.99 quantile) the lids' mIoU rose 47.3 -> 55.3 % on ``synth_v1/val`` but fell
39.4 -> 36.9 % on ``evalsets_v1/val`` (and 49.9 -> 35.7 % on ``evalsets_mujoco/val``): the
lids there are thicker than the training family's, and a face alone does not show that."""
SIDE_CLASSES = ("hinge_door",)
"""The classes whose outer face and hinge edge are read from the body and handles around
them after the other fits (:mod:`.door_sides`)."""
DRAWER_DEPTH_RATIO = DepthConfig().ratio
"""The camera stage's default drawer depth ratio (:class:`~.drawer.DepthConfig`)."""
FIXED_HANDLES = frozenset({CLASS_IDS["line_fixed_handle"], CLASS_IDS["round_fixed_handle"]})
"""Handles fixed on a face: pulled, never turned."""
HANDLE_BEARING = frozenset({CLASS_IDS["slider_drawer"]})
"""Classes whose snapped front is searched for a handle standing off it."""


class CameraOptions(Protocol):
    """The post-processing switches the camera stage follows (``PostprocessConfig``)."""

    face_classes: list[str]
    split_classes: list[str]
    panel_classes: list[str]
    drawer_depth_ratio: float | None
    extent_quantile: float


def mount_fitter(class_name: str, extent_quantile: float = 0.99) -> MountOnFace:
    """The camera-stage fitter of a part mounted on a face: a line handle's box along its
    bar, a round part's as wide as it is long, a knob's front spanning its face."""
    shape = "bar" if class_name == "line_fixed_handle" else "flat"
    if shape == "flat" and SYMMETRY.get(CLASS_IDS[class_name]) == "zinf":
        shape = "round"
    config = MountConfig(extent_quantile=extent_quantile)
    return MountOnFace(shape=shape, spans_face=class_name == "hinge_knob", config=config)


def camera_fitters(class_name: str, options: CameraOptions) -> tuple[Fitter, ...]:
    """The camera-frame fitters of a class, in order (none: the alignment's box stays)."""
    if class_name in options.face_classes:
        split = (SplitOnFace(),) if class_name in options.split_classes else ()
        return (*split, mount_fitter(class_name, options.extent_quantile))
    if class_name in options.panel_classes:
        drawer = class_name == "slider_drawer"
        fitters: tuple[Fitter, ...] = (
            SquareToFace(),
            SnapToOutline(),
            CentreOnOutline(widen=drawer),
        )
        if drawer and options.drawer_depth_ratio is not None:
            fitters += (DepthFromBody(DepthConfig(ratio=options.drawer_depth_ratio)),)
        return fitters
    return ()


def side_fitter() -> DoorSides:
    """The camera-stage step that turns doors onto the face and hinge edge their
    surroundings show; it runs on a view's parts together (a door's handles are parts of
    their own), after each part's fitters."""
    return DoorSides()


_BASE_FITTERS: dict[int, Fitter] = {
    CLASS_IDS["slider_drawer"]: DrawerSnap(),
    CLASS_IDS["hinge_door"]: DoorSnap(),
    CLASS_IDS["hinge_lid"]: LidSnap(),
    CLASS_IDS["hinge_handle"]: ArchSnap(),
    CLASS_IDS["line_fixed_handle"]: FixedHandleSnap(),
    CLASS_IDS["round_fixed_handle"]: FixedHandleSnap(),
}


def base_fitter(class_id: int) -> Fitter | None:
    """The base-frame fitter that snaps a class's grasped faces (None: no grasp face)."""
    return _BASE_FITTERS.get(int(class_id))


def fit_with(
    fitters: tuple[Fitter, ...], part: PartEstimate, context: FitContext
) -> tuple[list[PartEstimate], list[Refinement]]:
    """``part`` through ``fitters`` in turn (a fitter that splits a part passes every piece
    on), with every fitter's note."""
    parts, notes = [part], []
    for fitter in fitters:
        fits: list[Fit] = [fitter(p, context) for p in parts]
        parts = [p for fit in fits for p in fit.parts]
        notes += [fit.note for fit in fits]
    return parts, notes


def class_name(part: PartEstimate) -> str:
    """The class name of a part (for messages)."""
    return CLASS_NAMES[int(part.class_id)]


def no_face(part: PartEstimate) -> Refinement:
    """The note of a part whose class has no base-frame fitter."""
    return Refinement(np.zeros(3), False, f"no grasp face for {part.class_name}")
