"""A drawer's front fitted to the object's points the network labelled as drawer, for when its
drawer instances fail (none survives the NPCS alignment, or none can be planned on).

The network labels a chest's drawer fronts well point by point, but its offsets and NPCS on
a row of alike fronts are often too confused for any instance to survive the alignment: then
it reports no drawer at all, though the fronts are plain in the points. The fronts of a
piece of furniture stand in one upright plane; the largest connected patch of drawer points
in the plane through most of them is a front (or a row of them), and the handle standing off
it (:func:`~yoeo_robot.run.refine.panel_handle`) is one drawer's handle: the tasks grasp it
and pull along the plane's normal.

The box: x along the plane and level, y up, z the plane's normal toward ``front`` (the
scene-format frame of a slider_drawer); width and height the patch's extent; the depth,
which no view of the front shows, that of the object's points behind the patch (within
:data:`DEPTH_RANGE_M`). Frames: base frame (``up`` the world's up), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yoeo_robot.parts import CLASS_IDS, PartEstimate

__all__ = ["FrontFit", "fit_front"]

MIN_POINTS = 150
"""Drawer points needed for a front."""
PATCH_RADIUS_M = 0.02
"""Points of the plane closer than this are one patch."""
EXTENT_PERCENTILE = 1.0
"""The patch's extent runs from this percentile of its points to its complement (a few
stray points do not widen it)."""
MIN_SIZE_M = 0.06
"""A front is at least this wide and tall."""
DEPTH_RANGE_M = (0.10, 0.60)
"""The drawer's depth: the object's depth behind the patch, within this range."""
DEPTH_MARGIN_M = 0.03
"""... of the points behind the patch's outline grown by this."""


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
) -> FrontFit:
    """The slider_drawer whose front is the largest patch of ``points`` (M,3; those labelled
    drawer) in the upright plane through most of them, with ``score``; ``context`` (K,3) are
    all of the object's points (for the depth), ``front`` the horizontal direction the object
    faces (see the module docstring)."""
    from yoeo_robot.run.refine import PANEL_BAND_M, panel_frame
    from yoeo_robot.segmentation.cluster import euclidean_clusters

    pts = np.asarray(points, dtype=float)
    if len(pts) < MIN_POINTS:
        return FrontFit(None, reason=f"{len(pts)} drawer points (need {MIN_POINTS})")
    panel = panel_frame(pts, np.eye(3), np.zeros(3), np.asarray(up, float), np.asarray(front))
    if panel is None:
        return FrontFit(None, reason="no upright plane through the drawer points")
    R, _, on_plane = panel
    local = (pts - on_plane) @ R
    in_plane = np.flatnonzero(np.abs(local[:, 2]) < PANEL_BAND_M)
    plane = local[in_plane]
    if len(plane) < MIN_POINTS:
        return FrontFit(None, reason=f"{len(plane)} drawer points in the plane")
    labels = euclidean_clusters(plane, radius_m=PATCH_RADIUS_M, voxel_m=0.005, min_points=1)
    if labels.max(initial=-1) < 0:
        return FrontFit(None, reason="no patch in the plane")
    members = labels == int(np.argmax(np.bincount(labels[labels >= 0])))
    patch = plane[members]
    if len(patch) < MIN_POINTS:
        return FrontFit(None, reason=f"the largest patch holds {len(patch)} points")
    lo = np.percentile(patch[:, :2], EXTENT_PERCENTILE, axis=0)
    hi = np.percentile(patch[:, :2], 100.0 - EXTENT_PERCENTILE, axis=0)
    size = hi - lo
    if np.any(size < MIN_SIZE_M):
        return FrontFit(None, reason=f"the patch is {size[0]:.2f} x {size[1]:.2f} m")
    # the depth: the object's points behind the patch's outline (grown: the top and the
    # sides the camera sees stand on the outline's rim)
    behind = (np.asarray(context, dtype=float) - on_plane) @ R
    inside = np.all(
        (behind[:, :2] >= lo - DEPTH_MARGIN_M) & (behind[:, :2] <= hi + DEPTH_MARGIN_M), axis=1
    )
    depths = -behind[inside, 2]
    depths = depths[depths > PANEL_BAND_M]
    seen = float(np.percentile(depths, 98.0)) if len(depths) else 0.0
    depth = float(np.clip(seen, *DEPTH_RANGE_M))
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
