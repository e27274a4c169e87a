"""A hinged lid's outline: which edge is hinged and how far its top reaches.

A lid's outline fixes its axes up to quarter turns, which a network estimate often misses;
a box or chest opens toward the side it is used from, its hinge at the back. So the box is
turned in its plane onto the smallest rectangle around the lid's top, its free edge (+y)
toward the front; a round lid's outline shows no axes, and its free edge is put straight
toward the front. The top is taken from the object's points in the plane of the lid's top
face connected to its own (nothing else of a closed box lies there), so a lid the network
segmented only in part still gets its full outline. A handle standing off the free edge at
the lid's own height lies in that plane too: the outline narrows where the lid's edge ends,
and what reaches on beyond it is cut off the lid (:func:`front_tab`); the handles on a
snapped lid are then looked for standing off its free edge and its top (:func:`lid_handles`).
Base frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from yoeo_robot.partfit.drawer import HandleConfig, panel_handle
from yoeo_robot.partfit.geometry import to_local, turn_about_z
from yoeo_robot.partfit.panels import (
    SnapConfig,
    outer_face,
    place_panel,
    snap,
    turn_onto_face,
)
from yoeo_robot.partfit.protocol import Fit, FitContext
from yoeo_robot.parts import PartEstimate
from yoeo_robot.segmentation.cluster import euclidean_clusters, min_area_rectangle

__all__ = [
    "EDGE_HANDLE",
    "LidConfig",
    "LidSnap",
    "TabConfig",
    "front_tab",
    "is_round",
    "lid_handles",
    "lid_patch",
    "lid_yaw",
]


@dataclass(frozen=True)
class TabConfig:
    """:func:`front_tab`: what reaches beyond a lid's free edge in the plane of its top."""

    bin_m: float = 0.005
    """The outline's width is read in strips this deep along y [m] ..."""
    full_share: float = 0.5
    """... and the lid ends at the first strip beyond its middle narrower than this share of
    its width (a rounded corner narrows it by less until its last millimetre) ..."""
    edge_share: float = 0.8
    """... when one of the two strips before it is at least this share of it: the lid ends
    abruptly there (an oval narrows gradually: its tip is lid, not a tab) ..."""
    drop_share: float | None = 0.5
    """... or when it is narrower than this share of the wider of those two (a lid's front
    rim seen at a slant narrows the last centimetre first; an oval's strips narrow by less,
    but for its last few millimetres, which fall under ``min_depth_m``); None: only
    ``edge_share`` ..."""
    min_depth_m: float = 0.012
    """... when what lies beyond reaches at least this far ..."""
    min_points: int = 10
    """... with at least this many points ..."""
    max_share: float = 0.3
    """... and at most this share of the patch's."""


def front_tab(local: np.ndarray, config: TabConfig = TabConfig()) -> np.ndarray:
    """(M,) bool: the points of a lid's top patch ``local`` (box frame, free edge toward +y)
    beyond the lid's own free edge. Walking from the middle of the patch toward +y, the lid
    ends at the first strip narrower than ``full_share`` of its width (an empty strip, the
    gap before a bar on posts, too), and does so abruptly (``edge_share``); all False when
    it narrows gradually, or what lies beyond is too short, too few points or too large a
    share of them to be a handle."""
    local = np.asarray(local, dtype=float)
    none = np.zeros(len(local), dtype=bool)
    if len(local) < 2 * config.min_points:
        return none
    x, y = local[:, 0], local[:, 1]
    strip = np.floor((y - y.min()) / config.bin_m).astype(int)
    count = strip.max() + 1
    lo = np.full(count, np.inf)
    hi = np.full(count, -np.inf)
    np.minimum.at(lo, strip, x)
    np.maximum.at(hi, strip, x)
    width = np.where(hi >= lo, hi - lo, 0.0)
    middle = int(np.floor((np.median(y) - y.min()) / config.bin_m))
    full = float(np.median(width[: middle + 1]))
    if full <= 0.0:
        return none
    narrow = np.flatnonzero(width[middle:] < config.full_share * full)
    if len(narrow) == 0:
        return none
    edge = middle + int(narrow[0])
    before = float(np.max(width[max(edge - 2, 0) : edge], initial=0.0))
    abrupt = before >= config.edge_share * full or (
        config.drop_share is not None and width[edge] < config.drop_share * before
    )
    if not abrupt:
        return none
    tab = strip >= edge
    depth = float(y.max() - (y.min() + edge * config.bin_m))
    enough = config.min_points <= int(tab.sum()) <= config.max_share * len(local)
    return tab if depth >= config.min_depth_m and enough else none


EDGE_HANDLE = HandleConfig(standoff_m=(-0.01, 0.08), min_points=10, rim_y_m=-0.02, min_bar_m=0.03)
"""A handle on a lid's free edge, among the points beyond it: searched for as on a drawer's
front, from the edge on, in an outline grown 2 cm above and below the lid's thickness; one
shorter than 3 cm along the edge is a knob (the top's slab cuts a knob on the edge to a
bar's thickness; the bars there are 4 cm long or more)."""


@dataclass(frozen=True)
class LidConfig:
    """:class:`LidSnap`: a lid's top and outline."""

    snap: SnapConfig = field(default_factory=SnapConfig)
    """The snap of its rims and top."""
    slab_m: float = 0.02
    """Object points within this slab around the lid's top face belong to the lid [m] ..."""
    reach_m: float = 0.3
    """... when within this of its estimated outline and connected to its own points [m]."""
    link_m: float = 0.015
    """Slab points this close (chained) are one patch [m]."""
    voxel_m: float = 0.0075
    """Voxel of the patch grouping (half the link) [m]."""
    min_points: int = 20
    """Fewer points show no outline."""
    outline_gain: float = 1.15
    """The box turns onto the smallest rectangle around the outline only when the rectangle
    along the estimated axes is this much larger (a near-square lid with rounded corners has
    a smallest rectangle at 45 deg that is only a little smaller)."""
    tab: TabConfig = field(default_factory=TabConfig)
    """What reaches beyond the free edge in the top's plane (a handle), cut off the lid."""
    level_deg: float = 20.0
    """A lid's top is searched for a handle when it lies within this of level."""
    deep_margin_m: float = 0.002
    """When the top's slab shows no handle on the free edge, a slab reaching this far under
    the lid's bottom face (as far over its top) is searched [m]."""
    round_gain: float = 1.15
    """An outline whose bounding rectangle grows by less than this over all angles is round
    (a circle: 1.0; a square: 2.0; a square with corners rounded by 0.42 of its side: 1.14)."""


def lid_patch(
    context: np.ndarray, own: np.ndarray, top: float, half: np.ndarray, config: LidConfig
) -> np.ndarray | None:
    """The object's points (part frame) on the lid's top face: those within the slab around
    the face's height that are connected to the lid's own points (one planar patch; other
    surfaces at that height, a panel beside the lid, are apart from it)."""
    near = np.abs(context[:, 2] - top) < config.slab_m / 2.0
    near &= np.all(np.abs(context[:, :2]) <= half[:2] + config.reach_m, axis=1)
    slab = context[near]
    if len(slab) < config.min_points:
        return None
    labels = euclidean_clusters(slab, radius_m=config.link_m, voxel_m=config.voxel_m, min_points=1)
    _, nearest = cKDTree(slab).query(own, k=1)
    votes = np.bincount(labels[nearest][labels[nearest] >= 0])
    if len(votes) == 0:
        return None
    return slab[labels == int(np.argmax(votes))]


def is_round(xy: np.ndarray, gain: float) -> bool:
    """Whether an outline (M,2) is round: its bounding rectangle has about the same area at
    every angle (within ``gain``; a square's doubles at 45 deg, a circle's does not change)."""
    areas = []
    for angle in np.radians(np.arange(0.0, 90.0, 7.5)):
        c, s = np.cos(angle), np.sin(angle)
        turned = xy @ np.array([[c, -s], [s, c]])
        areas.append(float(np.prod(np.ptp(turned, axis=0))))
    return max(areas) <= gain * min(areas)


def lid_yaw(R: np.ndarray, local: np.ndarray, front: np.ndarray, config: LidConfig) -> np.ndarray:
    """A lid's in-plane axes from its points ``local`` (box frame): the sides of the smallest
    rectangle around them (seen along the lid's normal), the free edge (+y) toward
    ``front``."""
    if len(local) < config.min_points:
        return R
    if is_round(local[:, :2], config.round_gain):
        z = R[:, 2]
        toward = front - (front @ z) * z
        if np.linalg.norm(toward) > 1e-6:
            y = R[:, 1]
            return turn_about_z(R, float(np.arctan2(np.cross(y, toward) @ z, y @ toward)))
        return R
    _, sides, angle = min_area_rectangle(local[:, :2])
    along_estimate = float(np.prod(np.ptp(local[:, :2], axis=0)))
    if along_estimate <= config.outline_gain * float(np.prod(sides)):
        angle = 0.0  # the estimated axes fit the outline about as well: keep them
    best, best_dot = R, -np.inf
    for quarter in range(4):
        candidate = turn_about_z(R, angle + quarter * np.pi / 2.0)
        dot = float(candidate[:, 1] @ front)
        if dot > best_dot:
            best, best_dot = candidate, dot
    return best


@dataclass(frozen=True)
class LidSnap:
    """Base stage: a lid's top onto the plane of its points, turned onto its outline with
    its free edge toward the front, its rims onto those of its top."""

    config: LidConfig = field(default_factory=LidConfig)
    name: str = "lid outline"

    def __call__(self, part: PartEstimate, context: FitContext) -> Fit:
        config = self.config

        def turn(R, t, half, pts):
            R = turn_onto_face(R, t, pts, config.snap)
            top = outer_face(to_local(pts, R, t)[:, 2], config.snap)
            if context.points is not None:
                object_local = to_local(np.asarray(context.points, dtype=float), R, t)
                lid = lid_patch(object_local, to_local(pts, R, t), top, half, config)
                if lid is not None and len(lid) >= len(pts):
                    pts = lid @ R.T + t
            if context.front is not None:
                front = np.asarray(context.front, dtype=float)
                R = lid_yaw(R, to_local(pts, R, t), front, config)
                local = to_local(pts, R, t)
                if not is_round(local[:, :2], config.round_gain):
                    pts = pts[~front_tab(local, config.tab)]
            return R, half, pts

        def place(local, half, extents, R, t):
            return place_panel(local, half, extents, config.snap)

        return snap(part, context, config.snap, place=place, turn=turn)


def _edge_handle(
    lid: PartEstimate,
    local: np.ndarray,
    own: np.ndarray,
    half: np.ndarray,
    config: LidConfig,
    edge: HandleConfig,
) -> PartEstimate | None:
    """The handle on a lid's free edge: the tab its top's patch (``config.slab_m`` thick)
    reaches beyond the edge (:func:`front_tab`), searched as a drawer's front is; None when
    there is none (or the outline is round)."""
    patch = lid_patch(local, own, half[2], half, config)
    if patch is None or is_round(patch[:, :2], config.round_gain):
        return None
    tab = patch[front_tab(patch, config.tab)]
    if not len(tab):
        return None
    R = np.asarray(lid.R, dtype=float)
    # the free edge as a panel: its x the lid's, its outward normal the lid's +y
    facing = replace(
        lid,
        R=np.column_stack([R[:, 0], -R[:, 2], R[:, 1]]),
        extents=np.array([2.0 * half[0], 2.0 * half[2], 2.0 * half[1]]),
    )
    return panel_handle(facing, tab @ R.T + np.asarray(lid.t, dtype=float), edge)


def lid_handles(
    lid: PartEstimate,
    context: np.ndarray,
    up: np.ndarray | None = None,
    config: LidConfig = LidConfig(),
    edge: HandleConfig = EDGE_HANDLE,
    top: HandleConfig = HandleConfig(),
) -> list[tuple[str, PartEstimate]]:
    """The handles on a snapped lid, from the object's points ``context``, each with the face
    it stands on: on its free edge (+y), the tab the top's outline reaches beyond the edge
    (:func:`front_tab`); on its top (+z), what stands off it (as on a drawer's front,
    :func:`~yoeo_robot.partfit.drawer.panel_handle`), looked for only on a lid lying within
    ``config.level_deg`` of level (``up`` the world's up; None: any lid): the top of an open
    lid faces the box's rim or the arm."""
    R = np.asarray(lid.R, dtype=float)
    t = np.asarray(lid.t, dtype=float)
    half = np.asarray(lid.extents, dtype=float) / 2.0
    context = np.asarray(context, dtype=float)
    local = to_local(context, R, t)
    found = []
    inside = np.all(np.abs(local) <= half + 1e-3, axis=1)
    if np.count_nonzero(inside) >= config.min_points:
        # the top's slab; then, when it shows no handle on the edge, one reaching the lid's
        # bottom face (a thick lid's edge handle sits at mid-height, under the top's slab)
        deep = 2.0 * (2.0 * float(half[2]) + config.deep_margin_m)
        slabs = [config] + ([replace(config, slab_m=deep)] if deep > config.slab_m else [])
        for slab in slabs:
            handle = _edge_handle(lid, local, local[inside], half, slab, edge)
            if handle is not None:
                found.append(("free edge", handle))
                break
    level = up is None or float(R[:, 2] @ np.asarray(up, dtype=float)) >= np.cos(
        np.radians(config.level_deg)
    )
    if level:
        handle = panel_handle(lid, context, top)
        if handle is not None:
            found.append(("top", handle))
    return found
