"""Snap a detected part's box onto its own observed points where the task grasps it.

The network's pose is good to a few centimetres; a grasp needs the face it pinches to
within one. The points the network assigned to the part show those faces directly: the
front panel of a drawer, the top and the free edge of a lid, the top of a bucket handle's
arch. For each class the box is moved along its own axes so that the faces the tasks grasp
sit where the points put them; sizes and orientation stay as estimated. Two estimates:

- ``face``: a face seen head-on (a drawer's front): the median of the points within 2 cm
  of the outermost ones (a high percentile alone would sit two noise sigmas outside it);
- ``edge``: the rim of a seen face (a drawer's top edge): a high percentile along the axis
  (the points fill the face up to its rim); for a bucket handle, of the points around the
  middle of the arch only, and an arch shorter than its seen legs grows down to them (its
  pivot line, the box's bottom, follows);
- ``span``: both rims of a seen face (a lid's hinge and free edges): the low and high
  percentiles set the box's extent and centre along that axis, so the joint, placed on the
  box's rim by the class prior, lands on the real hinge.

Fixed handles move so that their centre sits behind the middle of their seen front. A lid
is also turned in its plane onto the outline of its points, its free edge toward the front
(the side the object is used from): that fixes which edge the hinge is on. A round lid's
outline shows no axes: its free edge is put straight toward the front.

Before the faces are placed, the box is turned so that the axis normal to its seen face
(the ``face`` axis) is the normal of a plane fitted to the points of that face: a plane
through thousands of points is good to a degree, the network's rotation to several, and a
drawer is pulled along that normal. A drawer's frame comes from the plane through most of
its points (RANSAC, then least-squares refits): its handle, a door's edge proud of it or a
strip of side wall would tilt or thicken a plane through all of them. A drawer's pull axis
is also made horizontal (normal to ``up``): drawers slide level in furniture standing on the
table, and one whose axis stays steeper than ``MAX_TURN_DEG`` is left unsnapped; likewise a
bucket handle's pivot line (its box x): a bucket on the table hangs its handle from level
pivots. A bucket handle's top and legs are read from its points in the arch's plane only
(the network gives it rim and wall points too).

Frames: part and points in the same frame (the base frame in the run), metres. A shift
larger than ``max_shift_m`` is not applied: then the points are more likely wrong than
the pose.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from yoeo_robot.geometry import dominant_plane
from yoeo_robot.parts import CLASS_IDS, PartEstimate

__all__ = ["FACES", "Refinement", "panel_frame", "refine_part", "refine_parts"]

FACES: dict[int, tuple[tuple[int, str], ...]] = {
    # front panel: its width and height, the front face
    CLASS_IDS["slider_drawer"]: ((0, "span"), (1, "span"), (2, "face")),
    # outer face: width, hinge-to-free-edge span, the face
    CLASS_IDS["hinge_door"]: ((0, "span"), (1, "span"), (2, "face")),
    # top face: along the hinge, hinge to free edge, the top
    CLASS_IDS["hinge_lid"]: ((0, "span"), (1, "span"), (2, "face")),
    CLASS_IDS["hinge_handle"]: ((2, "edge"),),  # the top of the arch
}
"""Box axes snapped to the points, and how, per class."""
MIN_SPAN_SHARE = 0.5
"""A span is fitted only when the points cover this share of the estimated extent."""
LID_SLAB_M = 0.02
"""Object points within this slab around a lid's top face belong to the lid."""
LID_REACH_M = 0.3
"""... when within this of the lid's estimated outline and connected to its own points."""
OUTLINE_GAIN = 1.15
"""A lid's box turns onto the smallest rectangle around its outline only when the rectangle
along the estimated axes is this much larger: a near-square lid with rounded corners has a
smallest rectangle at 45 deg that is only a little smaller, and its estimated axes stay."""
ROUND_GAIN = 1.15
"""An outline whose bounding rectangle grows by less than this over all angles is round
(a circle or an ellipse: 1.0; a square: 2.0; a square whose corners are rounded with a
radius of a third of its side: 1.3; of 0.42 of its side: 1.14)."""
FACE_BAND_M = 0.02
APEX_SHARE = 0.15
"""The middle of a bucket handle's arch: this share of its length on either side of x = 0."""

ARCH_BAND_M = 0.015
"""A bucket handle's own points lie within this of the plane of its arch (the box's x-z
plane) beyond half the bar's estimated thickness; the bucket's rim and wall points the network
gives the handle lie further off it."""
HANDLE_MAX_GROWTH = 0.5
"""A bucket handle's arch grows down to its legs' lowest seen points by at most this share of
its estimated height (lower points are more likely the bucket's than the legs')."""

_FIXED_HANDLES = (CLASS_IDS["line_fixed_handle"], CLASS_IDS["round_fixed_handle"])
_LEVEL_AXES = {CLASS_IDS["slider_drawer"]: 2}
MAX_TURN_DEG = 25.0
"""A fitted face normal further than this from the estimated axis is not used."""
PANEL_BAND_M = 0.015
"""Points within this of a drawer's fitted front plane are refitted."""
PANEL_MAX_TILT_DEG = 30.0
"""A drawer's front is upright: a fitted plane whose normal leaves the horizontal by more
than this is not the front."""


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine_part` did: the turn [deg] and the shift (3,) [m, part axes]
    applied, or why nothing was; ``found_by`` what found the part: ``"network"``, or a step
    after it that added it (``"arch fit"``: fitted whole to its points,
    :mod:`yoeo_robot.run.arch`; ``"drawer front"``: standing off a drawer's front,
    :func:`panel_handle`; ``"front fit"``: a drawer's front fitted to the points labelled
    drawer, :mod:`yoeo_robot.run.front`)."""

    shift_m: np.ndarray
    applied: bool
    reason: str = ""
    turn_deg: float = 0.0
    found_by: str = "network"

    @property
    def fitted(self) -> bool:
        """The part was fitted whole to its points rather than snapped."""
        return self.found_by == "arch fit"

    @property
    def last_resort(self) -> bool:
        """The part stands in for the network's when those fail: planned on after them."""
        return self.found_by == "front fit"

    def to_dict(self) -> dict:
        return {
            "shift_m": np.round(self.shift_m, 5).tolist(),
            "turn_deg": round(self.turn_deg, 3),
            "applied": self.applied,
            "fitted": self.fitted,
            "found_by": self.found_by,
            "reason": self.reason,
        }


def _horizontal(v: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """The unit vector along ``v`` with its component along ``up`` removed (None when ``v``
    is vertical)."""
    u = np.asarray(up, dtype=float) / np.linalg.norm(up)
    level = v - (v @ u) * u
    norm = float(np.linalg.norm(level))
    return level / norm if norm > 1e-6 else None


def _align(R: np.ndarray, axis: int, target: np.ndarray) -> np.ndarray:
    """``R`` turned by the smallest rotation that brings its column ``axis`` onto the unit
    vector ``target``."""
    from yoeo_robot.geometry import rotation_about

    current = R[:, axis]
    cross = np.cross(current, target)
    sin = float(np.linalg.norm(cross))
    cos = float(current @ target)
    if sin < 1e-12:
        return R
    return rotation_about(cross / sin, float(np.arctan2(sin, cos))) @ R


def panel_frame(
    pts: np.ndarray, R: np.ndarray, half: np.ndarray, up: np.ndarray, front: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A drawer's frame from its points alone: z the normal of the plane through most of
    them (the front panel; a handle stands off it), levelled and turned toward ``front``,
    y up, x = y × z; and the estimated half extents carried onto the new axes (each new
    axis takes the extent of the estimated axis nearest it, so a box the network turned
    by a quarter keeps its width, height and depth); and a point on the plane. None when
    the points are no clear, roughly upright plane: then the estimate's axes stay."""
    centred = pts - pts.mean(axis=0)
    inliers = _dominant_plane(centred)
    if inliers is None:
        return None
    normal = None
    for _ in range(3):  # plane fit on the dominant plane's points, then refits near it
        fit = _plane(centred[inliers])
        if fit is None:
            return None
        normal, mean = fit
        inliers = np.abs((centred - mean) @ normal) < PANEL_BAND_M
    assert normal is not None
    u = np.asarray(up, dtype=float) / np.linalg.norm(up)
    if abs(float(normal @ u)) > np.sin(np.radians(PANEL_MAX_TILT_DEG)):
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


def _dominant_plane(points: np.ndarray, hypotheses: int = 200) -> np.ndarray | None:
    """Mask of the points (M,3) within a third of ``PANEL_BAND_M`` of the plane that holds most
    of them (RANSAC over planes through three points, fixed seed), None when under 20 points. A
    drawer's points are mostly its front, but the handle standing off it, a door's edge
    proud of it or a strip of the side wall can make up a fifth: a plane fitted to all of
    them is tilted or too thick, the plane through most of them is the front."""
    if len(points) < 20:
        return None
    # scored in a third of the band: a plane halfway between the front and a strip 3 cm
    # proud of it would hold both within the full band
    return dominant_plane(points, np.random.default_rng(0), hypotheses, PANEL_BAND_M / 3.0, 2000)


def _lid_patch(
    context: np.ndarray, own: np.ndarray, top: float, half: np.ndarray
) -> np.ndarray | None:
    """The object's points (part frame) on the lid's top face: those within the slab around
    the face's height that are connected to the lid's own points (one planar patch; other
    surfaces at that height, a panel beside the lid, are apart from it)."""
    from scipy.spatial import cKDTree

    from yoeo_robot.segmentation.cluster import euclidean_clusters

    near = np.abs(context[:, 2] - top) < LID_SLAB_M / 2.0
    near &= np.all(np.abs(context[:, :2]) <= half[:2] + LID_REACH_M, axis=1)
    slab = context[near]
    if len(slab) < 20:
        return None
    labels = euclidean_clusters(slab, radius_m=0.015, voxel_m=0.0075, min_points=1)
    _, nearest = cKDTree(slab).query(own, k=1)
    votes = np.bincount(labels[nearest][labels[nearest] >= 0])
    if len(votes) == 0:
        return None
    return slab[labels == int(np.argmax(votes))]


def _is_round(xy: np.ndarray) -> bool:
    """Whether an outline (M,2) is round: its bounding rectangle has about the same area at
    every angle (a square's doubles at 45 deg, a circle's does not change)."""
    areas = []
    for angle in np.radians(np.arange(0.0, 90.0, 7.5)):
        c, s = np.cos(angle), np.sin(angle)
        turned = xy @ np.array([[c, -s], [s, c]])
        areas.append(float(np.prod(np.ptp(turned, axis=0))))
    return max(areas) <= ROUND_GAIN * min(areas)


def _lid_yaw(R: np.ndarray, local: np.ndarray, front: np.ndarray) -> np.ndarray:
    """A lid's in-plane axes from its points: the sides of the smallest rectangle around them
    (seen along the lid's normal), the free edge (+y) toward ``front``. A lid's outline fixes
    its axes up to quarter turns, which a network estimate often misses; a box or chest
    opens toward the side it is used from, its hinge at the back."""
    from yoeo_robot.geometry import rotation_about
    from yoeo_robot.segmentation.cluster import min_area_rectangle

    if len(local) < 20:
        return R
    if _is_round(local[:, :2]):
        # a round lid's outline shows no axes: its free edge is the side toward the front
        z = R[:, 2]
        toward = front - (front @ z) * z
        if np.linalg.norm(toward) > 1e-6:
            y = R[:, 1]
            angle = float(np.arctan2(np.cross(y, toward) @ z, y @ toward))
            return rotation_about(z, angle) @ R
        return R
    _, sides, angle = min_area_rectangle(local[:, :2])
    along_estimate = float(np.prod(np.ptp(local[:, :2], axis=0)))
    if along_estimate <= OUTLINE_GAIN * float(np.prod(sides)):
        angle = 0.0  # the estimated axes fit the outline about as well: keep them
    best, best_dot = R, -np.inf
    for quarter in range(4):
        turn = rotation_about(R[:, 2], angle + quarter * np.pi / 2.0)
        candidate = turn @ R
        dot = float(candidate[:, 1] @ front)
        if dot > best_dot:
            best, best_dot = candidate, dot
    return best


def _face_normal(local: np.ndarray, axis: int, percentile: float) -> np.ndarray | None:
    """Unit normal (part axes) of the plane through the points of the face on +``axis``."""
    level = _face(local[:, axis], percentile)
    fit = _plane(local[np.abs(local[:, axis] - level) < FACE_BAND_M / 2.0])
    if fit is None:
        return None
    normal = fit[0]
    return normal if normal[axis] >= 0 else -normal


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(unit normal, mean) of the plane through ``points`` (M,3), or None when they are too
    few (under 20) or too scattered to be a plane."""
    if len(points) < 20:
        return None
    mean = points.mean(axis=0)
    _, singular, vt = np.linalg.svd(points - mean, full_matrices=False)
    if singular[1] < 1e-9 or singular[2] > 0.3 * singular[1]:
        return None
    return vt[2], mean


def _face(values: np.ndarray, percentile: float) -> float:
    outer = float(np.percentile(values, percentile))
    return float(np.median(values[values >= outer - FACE_BAND_M]))


def refine_part(
    part: PartEstimate,
    points: np.ndarray,
    *,
    up: np.ndarray | None = None,
    front: np.ndarray | None = None,
    context: np.ndarray | None = None,
    percentile: float = 98.5,
    min_points: int = 20,
    max_shift_m: float = 0.10,
) -> tuple[PartEstimate, Refinement]:
    """The part with its box turned and moved onto ``points`` (M,3), its own observed points
    (same frame as the part; ``up`` the world's up in it, ``front`` the horizontal direction
    the object faces, toward the arm and the camera), and what was done. ``context`` are the
    whole object's points: a lid's outline is taken from those in the plane of its top face
    (nothing else of a closed box lies there), so a lid the network segmented only in part
    still gets its full outline."""
    pts = np.asarray(points, dtype=float)
    zero = np.zeros(3)
    cid = int(part.class_id)
    if cid not in FACES and cid not in _FIXED_HANDLES:
        return part, Refinement(zero, False, f"no grasp face for {part.class_name}")
    if len(pts) < min_points:
        return part, Refinement(zero, False, f"{len(pts)} points (need {min_points})")
    R0 = np.asarray(part.R, dtype=float)
    R = R0
    t = np.asarray(part.t, dtype=float)
    half = np.asarray(part.extents, dtype=float) / 2.0
    extents = 2.0 * half
    panel = None
    if cid == CLASS_IDS["slider_drawer"] and up is not None and front is not None:
        panel = panel_frame(pts, R, half, np.asarray(up, float), np.asarray(front, float))
        if panel is not None:
            R, half, _ = panel
            extents = 2.0 * half
    local = (pts - t) @ R
    for axis, kind in FACES.get(cid, ()):
        if kind != "face":
            continue
        normal = _face_normal(local, axis, percentile)
        if normal is not None:
            target = R @ normal
            if cid in _LEVEL_AXES and up is not None and _LEVEL_AXES[cid] == axis:
                level = _horizontal(target, up)
                if level is not None:
                    target = level
            angle = float(np.degrees(np.arccos(np.clip(target @ R[:, axis], -1.0, 1.0))))
            if angle <= MAX_TURN_DEG:
                R = _align(R, axis, target)
        break
    if cid == CLASS_IDS["slider_drawer"] and up is not None:
        u = np.asarray(up, dtype=float) / np.linalg.norm(up)
        tilt = float(np.degrees(np.arcsin(min(1.0, abs(float(R[:, 2] @ u))))))
        if tilt > MAX_TURN_DEG:
            # drawers slide level: a pull axis this steep is not one (often a tray or a
            # door's edge the network took for a front), and nothing is built on it
            return part, Refinement(zero, False, f"pull axis {tilt:.0f} deg from level")
    if cid == CLASS_IDS["hinge_lid"]:
        top = _face(((pts - t) @ R)[:, 2], percentile)
        if context is not None:
            lid = _lid_patch((np.asarray(context, dtype=float) - t) @ R, (pts - t) @ R, top, half)
            if lid is not None and len(lid) >= len(pts):
                pts = lid @ R.T + t
        if front is not None:
            R = _lid_yaw(R, (pts - t) @ R, np.asarray(front, dtype=float))
    if cid == CLASS_IDS["hinge_handle"] and up is not None:
        # a bucket standing on the table hangs its handle from level pivots
        level = _horizontal(R[:, 0], up)
        if level is not None:
            if float(np.degrees(np.arccos(np.clip(level @ R[:, 0], -1.0, 1.0)))) <= MAX_TURN_DEG:
                R = _align(R, 0, level)
    turn = float(np.degrees(np.arccos(np.clip((np.trace(R0.T @ R) - 1.0) / 2.0, -1.0, 1.0))))
    local = (pts - t) @ R
    shift = np.zeros(3)
    spanned = np.zeros(3, dtype=bool)
    grown = 0.0
    if cid in _FIXED_HANDLES:
        # the camera sees the handle's front (+z): its centre lies half a depth behind
        shift[:2] = np.median(local[:, :2], axis=0)
        shift[2] = _face(local[:, 2], percentile) - half[2]
    elif cid == CLASS_IDS["hinge_handle"]:
        # the arch's top is where the grasp goes: only its own points show it (the legs of
        # a tilted arch stand lower), those in the arch's plane (rim and wall points the
        # network gave the handle stand beyond the top along z when the arch leans over them)
        in_plane = np.abs(local[:, 1]) <= half[1] + ARCH_BAND_M
        local = local[in_plane]
        middle = np.abs(local[:, 0]) <= APEX_SHARE * 2.0 * half[0]
        if np.count_nonzero(middle) < 5:
            return part, Refinement(zero, False, "the top of the arch is not seen")
        top = float(np.percentile(local[middle, 2], percentile))
        shift[2] = top - half[2]
        # the pivots sit at the box's bottom, where the legs end: a box whose bottom stands
        # above the legs' lowest seen points is too short, and a swing about its pivot line
        # falls short of the angle asked for, so it grows down to them (never shorter: the
        # legs' ends are often hidden in the ears they hang from)
        low = float(np.percentile(local[:, 2], 100.0 - percentile))
        grow = (top - low) - extents[2]
        if 0.0 < grow <= HANDLE_MAX_GROWTH * extents[2]:
            grown = grow
    else:
        for axis, kind in FACES[cid]:
            values = local[:, axis]
            if kind == "span":
                lo = float(np.percentile(values, 100.0 - percentile))
                hi = float(np.percentile(values, percentile))
                if hi - lo >= MIN_SPAN_SHARE * 2.0 * half[axis]:
                    shift[axis] = (lo + hi) / 2.0
                    extents[axis] = hi - lo
                    spanned[axis] = True
                    continue
                kind = "edge"  # a partial view: keep the size, place the outer rim
            if kind == "face" and panel is not None:
                level = float((panel[2] - t) @ R[:, axis])  # on the panel, not a handle
            elif kind == "face":
                level = _face(values, percentile)
            else:
                level = float(np.percentile(values, percentile))
            shift[axis] = float(level) - extents[axis] / 2.0
    # a face moved far means the points are not the part's; a fitted span may move the
    # centre by half the size the network missed, and a drawer's front found on a clear
    # plane may move its centre by the depth the network missed
    placed = shift.copy()
    placed[spanned] = 0.0
    if panel is not None:
        placed[2] = 0.0  # the front sits on a clear upright plane of the points
    if float(np.linalg.norm(placed)) > max_shift_m:
        return part, Refinement(shift, False, f"shift {np.linalg.norm(placed):.3f} m too large")
    if grown:
        # the apex stays where the points put it; the bottom (and the pivot line) goes down
        shift[2] -= grown / 2.0
        extents[2] += grown
    refined = replace(
        part, R=R, t=t + R @ shift, extents=extents, scale=float(np.linalg.norm(extents))
    )
    if part.joint_axis is not None and part.joint_type:
        # the joint keeps its place in the part's box: re-derive it from the class prior
        refined = replace(refined, joint_axis=None, joint_origin=None).with_prior_joint()
    why = f"arch grown {grown * 100:.1f} cm down to its legs" if grown else ""
    return refined, Refinement(shift, True, why, turn_deg=turn)


def refine_parts(
    parts: list[PartEstimate], points_of: list[np.ndarray | None], **options
) -> tuple[list[PartEstimate], list[Refinement]]:
    """:func:`refine_part` for every part (``points_of[i]`` its points, or None)."""
    out, notes = [], []
    for part, pts in zip(parts, points_of, strict=True):
        if pts is None:
            out.append(part)
            notes.append(Refinement(np.zeros(3), False, "no points"))
            continue
        refined, note = refine_part(part, pts, **options)
        out.append(refined)
        notes.append(note)
    return out, notes


HANDLE_STANDOFF_M = (0.008, 0.08)
"""A drawer's handle: object points this far in front of its front panel [m] ..."""
HANDLE_MIN_POINTS = 15
"""... at least this many, connected, inside the panel's outline (1 cm in from its rim) ..."""
HANDLE_MAX_SPAN_SHARE = 0.9
"""... spanning less than this share of the outline's width (an edge proud of the front runs
across all of it)."""


def panel_handle(drawer: PartEstimate, context: np.ndarray) -> PartEstimate | None:
    """A handle on a refined drawer's front found from the object's points alone: the largest
    connected group of points standing off the panel (see ``HANDLE_STANDOFF_M``) within its
    outline that does not run across all of it (see ``HANDLE_MAX_SPAN_SHARE``), as a
    ``line_fixed_handle`` box along its longer side (a bar) or a
    ``round_fixed_handle`` (a knob), frame per the scene-format spec; None when there is none.

    The network finds drawers far more often than the handles on them (a handle is 1-2 % of an
    object's points); the tasks grasp the handle when there is one.
    """
    from yoeo_robot.geometry import make_T
    from yoeo_robot.parts import CLASS_IDS
    from yoeo_robot.segmentation.cluster import euclidean_clusters

    R = np.asarray(drawer.R, dtype=float)
    t = np.asarray(drawer.t, dtype=float)
    half = np.asarray(drawer.extents, dtype=float) / 2.0
    local = (np.asarray(context, dtype=float) - t) @ R
    lo, hi = HANDLE_STANDOFF_M
    off = local[:, 2] - half[2]
    near = (off >= lo) & (off <= hi)
    near &= np.all(np.abs(local[:, :2]) <= np.maximum(half[:2] - 0.01, 0.0), axis=1)
    standing = local[near]
    if len(standing) < HANDLE_MIN_POINTS:
        return None
    labels = euclidean_clusters(standing, radius_m=0.015, voxel_m=0.005, min_points=1)
    if labels.max(initial=-1) < 0:
        return None
    # the largest group that does not run across the whole front: a door's or a lid's edge
    # standing proud of the drawer below it does, a handle never
    width = 2.0 * max(float(half[0]) - 0.01, 0.0)
    handle = None
    for group in np.argsort(-np.bincount(labels[labels >= 0]), kind="stable"):
        candidate = standing[labels == group]
        if len(candidate) < HANDLE_MIN_POINTS:
            return None
        span = float(np.ptp(candidate[:, 0]))
        if span < HANDLE_MAX_SPAN_SHARE * width:
            handle = candidate
            break
    if handle is None:
        return None
    box_lo, box_hi = handle.min(axis=0), handle.max(axis=0)
    box_lo[2] = half[2]  # the handle reaches back to the panel it is mounted on
    size = np.maximum(box_hi - box_lo, 0.01)
    centre = (box_lo + box_hi) / 2.0
    if max(size[0], size[1]) >= 2.0 * min(size[0], size[1]):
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
        score=0.5 * float(drawer.score),
        R=T[:3, :3],
        t=T[:3, 3],
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame=drawer.frame,
    )
