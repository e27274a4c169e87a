"""A drawer: its depth from the body behind it, its front from a plane, and its handle.

A drawer's front is upright and its pull axis level in furniture standing on the table: the
base-frame snap (:class:`DrawerSnap`) takes its frame from the plane through most of its
points (a handle, a door's edge proud of it or a strip of side wall would tilt or thicken a
plane through all of them) and refuses a pull axis far from level. The network finds drawers
far more often than the handles on them (a handle is 1-2 % of an object's points), so a
handle is also looked for standing off a snapped front (:func:`panel_handle`); and when no
drawer instance survives the alignment though its fronts are plain in the labelled points,
a front is fitted to them (:func:`fit_front`). In the camera frame a drawer's depth, which
a view of its front does not show, is joined with the object's extent behind the front
(:func:`depth_from_body`). Frames: base (``up`` the world's up) or camera, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from yoeo_robot.geometry import dominant_plane, make_T
from yoeo_robot.partfit.geometry import flat_plane, standing_blobs, to_local
from yoeo_robot.partfit.panels import SnapConfig, place_panel, snap, turn_onto_face
from yoeo_robot.partfit.protocol import Fit, FitContext, Refinement, change_note
from yoeo_robot.parts import CLASS_IDS, PartEstimate
from yoeo_robot.segmentation.cluster import euclidean_clusters

__all__ = [
    "DepthConfig",
    "DepthFromBody",
    "DrawerConfig",
    "DrawerSnap",
    "FrontConfig",
    "FrontFit",
    "HandleConfig",
    "depth_from_body",
    "fit_front",
    "panel_frame",
    "panel_handle",
]


@dataclass(frozen=True)
class DepthConfig:
    """:func:`depth_from_body`: a drawer's depth from the object behind its front."""

    ratio: float = 0.74
    """A drawer's depth over the object's extent behind its front: the median over the
    drawers matched on every eighth view of ``synth_v1/train`` (0.53-0.92 on val, 10-90 %)."""
    body_quantile: float = 0.99
    """The object's extent behind the front: this quantile of its points' depth there."""
    min_body_m: float = 0.05
    """Less than this behind the front (its frame, the depth noise of a front seen alone)
    says nothing of the body's depth [m]."""


def depth_from_body(
    part: PartEstimate, points: np.ndarray, config: DepthConfig = DepthConfig()
) -> PartEstimate:
    """``part`` (a drawer) with its depth the geometric mean of its own and ``ratio`` times
    the object's extent behind its front, the front staying where it is. ``points`` (N,3)
    are the object's; unchanged when they reach less than ``min_body_m`` behind the front."""
    R, t = np.asarray(part.R), np.asarray(part.t)
    extents = np.asarray(part.extents, dtype=float).copy()
    z = R[:, 2]
    front = float(t @ z) + extents[2] / 2.0  # the front face is at z = +ez/2 (spec)
    behind = float(np.quantile(front - np.asarray(points) @ z, config.body_quantile))
    if behind < config.min_body_m or extents[2] <= 0.0:
        return part
    depth = float(np.sqrt(extents[2] * config.ratio * behind))
    shift = (extents[2] - depth) / 2.0  # the box shrinks or grows behind its front
    extents[2] = depth
    return replace(part, t=t + shift * z, extents=extents).with_prior_joint()


@dataclass(frozen=True)
class DepthFromBody:
    """Camera stage: :func:`depth_from_body`."""

    config: DepthConfig = field(default_factory=DepthConfig)
    name: str = "depth from body"

    def __call__(self, part: PartEstimate, context: FitContext) -> Fit:
        out = depth_from_body(part, context.points, self.config)
        return Fit((out,), change_note(part, out))


@dataclass(frozen=True)
class DrawerConfig:
    """:class:`DrawerSnap` and :func:`panel_frame`: a drawer's front in the base frame."""

    snap: SnapConfig = field(default_factory=SnapConfig)
    """The snap of its rims and front."""
    band_m: float = 0.015
    """Points within this of the fitted front plane are refitted [m]."""
    max_tilt_deg: float = 30.0
    """A front is upright: a plane whose normal leaves the horizontal by more is not one."""
    hypotheses: int = 200
    """RANSAC planes tried for the plane through most of the points."""
    min_points: int = 20
    """Fewer points show no front."""
    score_points: int = 2000
    """Points each RANSAC plane is scored on (a random subset)."""


def _dominant_front(points: np.ndarray, config: DrawerConfig) -> np.ndarray | None:
    """Mask of the points (M,3) within a third of ``band_m`` of the plane that holds most of
    them (RANSAC, fixed seed), None when under ``min_points``. Scored in a third of the band:
    a plane halfway between the front and a strip 3 cm proud of it would hold both within the
    full band."""
    if len(points) < config.min_points:
        return None
    rng = np.random.default_rng(0)
    return dominant_plane(points, rng, config.hypotheses, config.band_m / 3.0, config.score_points)


def panel_frame(
    pts: np.ndarray,
    R: np.ndarray,
    half: np.ndarray,
    up: np.ndarray,
    front: np.ndarray,
    config: DrawerConfig = DrawerConfig(),
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A drawer's frame from its points alone: z the normal of the plane through most of
    them (the front panel; a handle stands off it), levelled and turned toward ``front``,
    y up, x = y × z; the estimated half extents carried onto the new axes (each new axis
    takes the extent of the estimated axis nearest it, so a box the network turned by a
    quarter keeps its width, height and depth); and a point on the plane. None when the
    points are no clear, roughly upright plane: then the estimate's axes stay."""
    centred = pts - pts.mean(axis=0)
    inliers = _dominant_front(centred, config)
    if inliers is None:
        return None
    normal = None
    for _ in range(3):  # plane fit on the dominant plane's points, then refits near it
        fit = flat_plane(centred[inliers], config.min_points)
        if fit is None:
            return None
        normal, mean = fit
        inliers = np.abs((centred - mean) @ normal) < config.band_m
    assert normal is not None
    u = np.asarray(up, dtype=float) / np.linalg.norm(up)
    if abs(float(normal @ u)) > np.sin(np.radians(config.max_tilt_deg)):
        return None  # not an upright panel: the points are not a drawer's front
    z = normal - (normal @ u) * u
    z /= np.linalg.norm(z)
    if z @ np.asarray(front, dtype=float) < 0:
        z = -z
    x = np.cross(u, z)
    frame = np.column_stack([x, u, z])
    on_plane = pts[inliers].mean(axis=0)
    nearest = np.argmax(np.abs(frame.T @ R), axis=1)  # new axis i ~ estimated axis nearest
    if len(set(nearest.tolist())) < 3:
        return frame, half, on_plane
    return frame, np.asarray(half, dtype=float)[nearest], on_plane


@dataclass(frozen=True)
class DrawerSnap:
    """Base stage: a drawer's frame from its front's plane, its pull axis level, its rims
    and front onto its points; a pull axis steeper than ``max_turn_deg`` is refused (often a
    tray or a door's edge the network took for a front)."""

    config: DrawerConfig = field(default_factory=DrawerConfig)
    name: str = "drawer front"

    def __call__(self, part: PartEstimate, context: FitContext) -> Fit:
        config = self.config.snap
        up, front = context.up, context.front
        u = None if up is None else np.asarray(up, dtype=float) / np.linalg.norm(up)
        on_plane: list[np.ndarray] = []

        def turn(R, t, half, pts):
            if up is not None and front is not None:
                panel = panel_frame(
                    pts, R, half, np.asarray(up, float), np.asarray(front, float), self.config
                )
                if panel is not None:
                    R, half, point = panel
                    on_plane.append(point)
            R = turn_onto_face(R, t, pts, config, level_up=u)
            if u is not None:
                tilt = float(np.degrees(np.arcsin(min(1.0, abs(float(R[:, 2] @ u))))))
                if tilt > config.max_turn_deg:
                    reason = f"pull axis {tilt:.0f} deg from level"
                    return Refinement(np.zeros(3), False, reason)
            return R, half, pts

        def place(local, half, extents, R, t):
            level = float((on_plane[0] - t) @ R[:, 2]) if on_plane else None
            return place_panel(local, half, extents, config, front_level=level)

        return snap(part, context, config, place=place, turn=turn)


@dataclass(frozen=True)
class HandleConfig:
    """:func:`panel_handle`: a handle standing off a drawer's front."""

    standoff_m: tuple[float, float] = (0.008, 0.08)
    """The handle's points stand this far in front of the front panel [m] ..."""
    min_points: int = 15
    """... at least this many, connected ..."""
    rim_m: float = 0.01
    """... inside the panel's outline this far in from its rim [m] ..."""
    rim_y_m: float | None = None
    """... along the panel's y this far in (negative: out) from its rim; None: ``rim_m``
    (a handle on a lid's edge stands off a face a lid's thickness tall) ..."""
    max_span_share: float = 0.9
    """... spanning less than this share of its width (an edge proud of the front runs
    across all of it)."""
    link_m: float = 0.015
    """Standing points this close (chained) are one group [m]."""
    bar_ratio: float = 2.0
    """A group this many times longer than wide is a bar, else a knob ..."""
    min_bar_m: float = 0.0
    """... and a group shorter than this is a knob whatever its width [m]."""
    min_size_m: float = 0.01
    """The smallest extent of a found handle [m]."""
    voxel_m: float = 0.005
    """Voxel of the grouping (a handle's bar is a few centimetres across) [m]."""
    score_share: float = 0.5
    """A found handle scores this share of its drawer's score (below the network's)."""


def panel_handle(
    drawer: PartEstimate, context: np.ndarray, config: HandleConfig = HandleConfig()
) -> PartEstimate | None:
    """A handle on a refined drawer's front found from the object's points alone: the largest
    connected group of points standing off the panel within its outline that does not run
    across all of it, as a ``line_fixed_handle`` box along its longer side (a bar) or a
    ``round_fixed_handle`` (a knob), frame per the scene-format spec; None when there is
    none."""
    R = np.asarray(drawer.R, dtype=float)
    t = np.asarray(drawer.t, dtype=float)
    half = np.asarray(drawer.extents, dtype=float) / 2.0
    local = to_local(np.asarray(context, dtype=float), R, t)
    lo, hi = config.standoff_m
    rim = np.array([config.rim_m, config.rim_m if config.rim_y_m is None else config.rim_y_m])
    inside = np.all(np.abs(local[:, :2]) <= np.maximum(half[:2] - rim, 0.0), axis=1)
    blobs = standing_blobs(
        local,
        local[:, 2] - half[2],
        lo,
        hi,
        radius_m=config.link_m,
        voxel_m=config.voxel_m,
        min_points=1,
        where=inside,
    )
    if sum(len(b) for b in blobs) < config.min_points:
        return None
    # the largest group that does not run across the whole front: a door's or a lid's edge
    # standing proud of the drawer below it does, a handle never
    width = 2.0 * max(float(half[0]) - config.rim_m, 0.0)
    handle = None
    for blob in blobs:
        candidate = local[blob]
        if len(candidate) < config.min_points:
            return None
        if float(np.ptp(candidate[:, 0])) < config.max_span_share * width:
            handle = candidate
            break
    if handle is None:
        return None
    box_lo, box_hi = handle.min(axis=0), handle.max(axis=0)
    box_lo[2] = half[2]  # the handle reaches back to the panel it is mounted on
    size = np.maximum(box_hi - box_lo, config.min_size_m)
    centre = (box_lo + box_hi) / 2.0
    long = max(size[0], size[1])
    if long >= config.bar_ratio * min(size[0], size[1]) and long >= config.min_bar_m:
        along = 0 if size[0] >= size[1] else 1
        x = R[:, along]
        z = R[:, 2]
        Rh = np.column_stack([x, np.cross(z, x), z])
        extents = np.array([size[along], size[1 - along], size[2]])
        cid = CLASS_IDS["line_fixed_handle"]
    else:
        Rh, extents, cid = R, size, CLASS_IDS["round_fixed_handle"]
    T = make_T(Rh, t + R @ centre)
    return PartEstimate(
        class_id=cid,
        score=config.score_share * float(drawer.score),
        R=T[:3, :3],
        t=T[:3, 3],
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame=drawer.frame,
    )


@dataclass(frozen=True)
class FrontConfig:
    """:func:`fit_front`: a drawer's front fitted to the points labelled drawer."""

    drawer: DrawerConfig = field(default_factory=DrawerConfig)
    """The front's plane."""
    min_points: int = 150
    """Drawer points needed for a front."""
    patch_radius_m: float = 0.02
    """Points of the plane closer than this are one patch [m]."""
    extent_percentile: float = 1.0
    """The patch's extent runs from this percentile to its complement (strays do not widen it)."""
    min_size_m: float = 0.06
    """A front is at least this wide and tall [m]."""
    depth_range_m: tuple[float, float] = (0.10, 0.60)
    """The drawer's depth: the object's depth behind the patch, within this range [m] ..."""
    depth_margin_m: float = 0.03
    """... of the points behind the patch's outline grown by this [m] ..."""
    depth_percentile: float = 98.0
    """... at this percentile of their depth (a few strays beyond the back do not count)."""
    voxel_m: float = 0.005
    """Voxel of the patch grouping [m]."""


@dataclass(frozen=True)
class FrontFit:
    """What :func:`fit_front` found: the part (None when none), the indices (into the points
    given) of the patch's points, and why there is none."""

    part: PartEstimate | None
    patch: np.ndarray | None = None
    reason: str = ""


def fit_front(
    points: np.ndarray,
    context: np.ndarray,
    up: np.ndarray,
    front: np.ndarray,
    *,
    score: float,
    config: FrontConfig = FrontConfig(),
) -> FrontFit:
    """The slider_drawer whose front is the largest patch of ``points`` (M,3; those labelled
    drawer) in the upright plane through most of them, with ``score``; ``context`` (K,3) are
    all of the object's points (for the depth), ``front`` the horizontal direction the object
    faces. The box: x along the plane and level, y up, z the plane's normal toward ``front``;
    width and height the patch's extent; the depth that of the object behind the patch."""
    pts = np.asarray(points, dtype=float)
    need = config.min_points
    if len(pts) < need:
        return FrontFit(None, reason=f"{len(pts)} drawer points (need {need})")
    band = config.drawer.band_m
    panel = panel_frame(
        pts, np.eye(3), np.zeros(3), np.asarray(up, float), np.asarray(front), config.drawer
    )
    if panel is None:
        return FrontFit(None, reason="no upright plane through the drawer points")
    R, _, on_plane = panel
    local = to_local(pts, R, on_plane)
    in_plane = np.flatnonzero(np.abs(local[:, 2]) < band)
    plane = local[in_plane]
    if len(plane) < need:
        return FrontFit(None, reason=f"{len(plane)} drawer points in the plane")
    labels = euclidean_clusters(
        plane, radius_m=config.patch_radius_m, voxel_m=config.voxel_m, min_points=1
    )
    if labels.max(initial=-1) < 0:
        return FrontFit(None, reason="no patch in the plane")
    members = labels == int(np.argmax(np.bincount(labels[labels >= 0])))
    patch = plane[members]
    if len(patch) < need:
        return FrontFit(None, reason=f"the largest patch holds {len(patch)} points")
    lo = np.percentile(patch[:, :2], config.extent_percentile, axis=0)
    hi = np.percentile(patch[:, :2], 100.0 - config.extent_percentile, axis=0)
    size = hi - lo
    if np.any(size < config.min_size_m):
        return FrontFit(None, reason=f"the patch is {size[0]:.2f} x {size[1]:.2f} m")
    # the depth: the object's points behind the patch's outline (grown: the top and the
    # sides the camera sees stand on the outline's rim)
    behind = to_local(np.asarray(context, dtype=float), R, on_plane)
    margin = config.depth_margin_m
    inside = np.all((behind[:, :2] >= lo - margin) & (behind[:, :2] <= hi + margin), axis=1)
    depths = -behind[inside, 2]
    depths = depths[depths > band]
    seen = float(np.percentile(depths, config.depth_percentile)) if len(depths) else 0.0
    depth = float(np.clip(seen, *config.depth_range_m))
    face = float(np.median(patch[:, 2]))
    centre = np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, face - depth / 2.0])
    extents = np.array([size[0], size[1], depth])
    part = PartEstimate(
        class_id=CLASS_IDS["slider_drawer"],
        score=float(score),
        R=R,
        t=on_plane + R @ centre,
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame="base",
    ).with_prior_joint()
    return FrontFit(part, in_plane[members])
