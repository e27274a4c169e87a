"""Part axes (and where a face shows them, centres and extents) from the faces their points
show: a plane through many points is good to a degree, the network's rotation to several.

Two steps, after the RANSAC-Umeyama alignment (:mod:`yoeo_robot.perception.postprocess`):

**Mounted parts** (:data:`FACE_CLASSES`: fixed handles, knobs, buttons) stand on a face of
their parent (a door, a drawer's front, a lid's top). By the canonical frames of the
scene-format spec their z axis points outward from that face, so z is the face's outward
normal; a line handle's x runs along its bar. The network's NPCS says this poorly for such
small parts: they hold 1-2 % of an object's points, and the shipped model's rotation was
30-37 deg off on ``synth_v1/val`` for line handles and knobs. The face around the part holds
hundreds of points. For each such part (:func:`mount_on_face`):

- the face: the points within the part's largest half extent plus :data:`FACE_REACH_M` of
  the part's median point that are neither the part's own nor labelled its class; a RANSAC
  plane (inliers within :data:`PLANE_TOLERANCE_M`) through them, refitted by PCA on its
  inliers, its normal turned toward the camera (the sensor sees a mounted part from the
  free side of its face; points are in the camera frame, camera at the origin);
- the rotation: z is that normal; x is the network's x made normal to z, except for a line
  handle whose bar (the principal axis of its points in the face's plane) lies more than
  :data:`MAX_BAR_TURN_RAD` from it: then x runs along the bar; y = z x x;
- the centre: for the new rotation, the fitted scale and the part's NPCS, the per-axis
  median of ``p - R (scale npcs)`` over the part's points (robust to the NPCS outliers the
  alignment left out). When the face's normal lies within :data:`MIN_TURN_RAD` of the
  aligned z (and a line handle's x stays), the alignment is as good as the plane, and its
  rotation and centre stay;
- the extents: from the part's points, as in the alignment, leaving out those within
  :data:`STANDOFF_M` of the face's plane (face points the clustering took in: they widened
  a line handle's box across its bar; on ``synth_v1/val`` mIoU 48.7 -> 48.8 %, A10 43.0 ->
  43.3 %, and on ``synth_closed/val`` 46.6 -> 47.5 % and 30.9 -> 32.0 %);
- the points the segmentation missed: whatever stands off the face beside a part is part of
  it (a face is flat around what is mounted on it), so the points near the part that stand
  off the face are taken in, whatever their label. A round part (knob, round handle,
  button: symmetric about z) takes those within :data:`GROW_M` of the box its own such
  points span, across the face and above its top, and leaves out its own points beyond
  the face's reach (strays of the clustering, which spread a knob's box over 10-20 cm). A
  line handle's bar takes those along the bar, in the band its own points span across it
  (widened by :data:`BAR_BAND_M`), out to the first gap of :data:`BAR_GAP_M`, from points
  up to :data:`BAR_REACH_M` further from the part's middle than the face's (the aligned box
  of a short labelled stretch of a long bar had stopped the bar's growth at the face's
  reach: on ``synth_v1/val`` line handles' mIoU 60.9 -> 62.8 %, on ``synth_closed/val``
  64.5 -> 65.2 %, where one oven's bar, 28 cm long, also grew onto 10 cm more and lost its
  A5; 25 cm took 65.8 % there but lost a match). The walk along the bar steps over its own
  points too: the span it starts from ends at quantiles, and its own points beyond them had
  read as a gap (``synth_closed/val`` line handles 65.2 -> 65.4 %, ``synth_v1/val`` the same
  figures). On
  ``synth_v1/val`` a matched line handle's cluster holds 53 points where the truth has 88
  (medians): its points span 1.7 of the posts' 2.8 cm of height, and a tenth of the boxes
  came out shorter than 0.61 of the bar;
- the box stands on the face: along z it reaches from the face's plane (its back, where the
  part is mounted) to the :data:`FRONT_QUANTILE` of its points' height, and its centre
  moves to the middle of the two, unless the plane lies more than :data:`MAX_BACK_GAP_M`
  behind the box its points span about the centre (a parallel plane further back: a
  drawer's handle stretched 10 cm deep to one, and the run grasped another drawer; 1 / 2 /
  3 cm gave mIoU 51.7 / 52.4 / 52.55 % on ``synth_v1/val``, 52.55 % without the bound). A
  line handle's bar is seen whole along and across, so along x and y its box is the span
  of its points (1-99 % quantiles, as for the panels' outline) and its centre that span's
  middle. The symmetric quantile about the aligned centre had added the centre's error
  twice and the front's depth noise; the box mIoU of line handles on ``synth_v1/val``
  35.9 -> 52.5 %, of knobs 35.0 -> 39.7 % (README, model card). Across the bar, though, the
  camera sees the bar's top and, at a slant, its side that faces the camera; the depth
  noise, along the rays, pushes half of that side's points out toward the camera, past the
  bar (a tenth of the points labelled line handle on ``synth_closed/val`` lie more than
  2 mm outside their true box on that side, 0.3 % on the other). So the span's end on that
  side is the :data:`NEAR_SIDE_QUANTILE` of its points (in proportion to the view's
  component across the bar, up to :data:`FULL_SLANT`; :func:`_span_facing`): line handles'
  mIoU 54.5 -> 60.9 % on ``synth_v1/val`` and 53.6 -> 64.5 % on ``synth_closed/val``, A5
  and A10 the same. The quantile at once on every slant gave 59.3 / 60.0 / 60.0 / 59.4 %
  and 60.9 / 62.3 / 63.1 / 63.3 % (0.1 / 0.15 / 0.2 / 0.25), the full quantile from 44 deg
  61.1 and 64.7 %, and the quantile half the side's share of the points (its height and the
  bar's width seen at the slant) 58.4 and 62.2 %. A knob's front is seen whole
  too, and is centred on its span the same way. A round part's box is as wide along y as
  along x (their mean). With the points taken in, on ``synth_v1/val`` mIoU 52.55 -> 53.6 %
  (line handles 52.5 -> 54.5 %, knobs 39.7 -> 45.8 %, round handles 69.0 -> 72.9 %), A10
  44.15 -> 44.44 %; on ``synth_closed/val`` 52.0 -> 53.4 % and 32.7 -> 33.5 %. Centring round
  handles on their span too cost them 72.9 -> 59.1 % (the side of their tall stem is seen);
  a 1.5 cm margin for round parts, 2 cm gaps along a bar, or a 1 cm margin across it were
  each worse.

Spans between quantiles fall short of a part's edges. A line handle's span along its bar,
from the :data:`OUTLINE_QUANTILE` to 1 minus it, is grown by 1 / (1 - 2 q), the length of
points spread evenly along it; a knob's span in the face's plane by 1 /
:data:`DISK_SPAN_FRACTION` (:func:`disk_span_fraction`: 0.934 for points spread evenly over
a round face). Knobs' boxes had come out 14 % narrower than the truth (median, every second
view of ``synth_v1/val``); on ``synth_v1/val`` / ``synth_closed/val``, before the split
below, knobs' mIoU 45.8 -> 49.2 % / 54.7 -> 57.7 % (one knob lost its match on the first),
line handles' 62.8 -> 63.0 % / 65.4 -> 65.9 %.

**A row of knobs clustered as one** (:func:`split_on_face`; ``split_classes`` of
:class:`~yoeo_robot.perception.postprocess.PostprocessConfig`): an appliance's knobs stand
1-3 cm apart, and their votes spread as far (the offsets of one oven's merged knobs ran over
9 cm), so one cluster took in two or three of them and its box spread over them (on every
second view of ``synth_v1/val`` five of 32 matched knobs were 1.4-2.9 times as wide as the
truth, at IoU 0.11-0.27). A knob is one blob standing off its face: the part's points more
than :data:`STANDOFF_M` off the face, seen in the face's plane and chained within
:data:`SPLIT_LINK_M`, make blobs; each of at least :data:`MIN_STANDOFF_POINTS` points
becomes a part (the part's class, score, rotation and scale; the part's points nearest that
blob; centred on it), and each then stands on its face as above. On ``synth_v1/val`` /
``synth_closed/val`` with the spans grown: A10 44.88 -> 46.68 % / 33.79 -> 35.99 % (knobs
44.4 -> 60.7 % / 50.3 -> 63.4 %), A5 37.53 -> 39.24 % / 28.37 -> 30.57 %, recall 45.75 ->
47.80 % / 41.34 -> 44.29 %, precision 74.01 -> 74.84 % / 77.78 -> 78.59 %; mIoU 55.53 ->
56.17 % / 57.45 -> 58.27 % by the split alone (its new matches lie below the mean), 56.65 %
/ 59.57 % with the spans grown (knobs 45.8 -> 55.6 % / 54.7 -> 61.4 %). Links of 1.2 / 1.6 /
2 / 2.5 / 3 cm gave A10 46.40 / 46.59 / 46.68 / 46.49 / 46.11 % and 35.60 / 35.79 / 35.99 /
35.32 / 35.03 % (without the spans grown).

The part keeps its pose when the face shows fewer than :data:`MIN_FACE_POINTS` points or
its plane fewer than :data:`MIN_PLANE_INLIERS` inliers.

**Panels** (:data:`PANEL_CLASSES`: doors, drawers, hinged lids): z is the normal of the
part's own main face (a door's outer face, a drawer's front, a lid's top). The dominant
plane of the part's points, as above but on its own points, turned to the side of the
network's z, replaces z when it lies within :data:`MAX_PANEL_TURN_RAD` of it, and more than
:data:`MIN_TURN_RAD` from it (further off,
the plane is more likely a drawer's side or a strip of wall than its front); x is the
network's x made normal to it (:func:`square_to_face`). Then the box turns about its z onto
the nearest side of the minimum-area rectangle around its points seen along z
(:func:`~yoeo_robot.segmentation.cluster.min_area_rectangle`; a door, a
drawer's front and a lid are rectangles, and one of their edges runs along x), when that
side lies within :data:`MAX_OUTLINE_TURN_RAD` of x and more than :data:`MIN_TURN_RAD` from
it (:func:`snap_to_outline`). Extents stay as aligned (re-reading them in the new frame
cost box IoU on the validation split), and so does the centre, except across a face seen
whole: along x and along y of the box, where its points' span (1-99 % quantiles) agrees
with its extent within :data:`OUTLINE_SPAN_TOLERANCE`, the box moves by the least that
puts the span inside it (:func:`centre_on_outline`). A drawer's box is also widened there:
along x or y, where its points span more than 1 + :data:`OUTLINE_SPAN_TOLERANCE` and at most
:data:`MAX_SPAN_RATIO` times its extent, the extent becomes the span, centred on it. The
extents come from the alignment's inliers, a subset of the drawer's points: on
``synth_v1/val`` 25 of 86 matched drawers came out under 0.8 of their true height while
their points spanned 0.92 of it (medians). Drawers' mIoU 50.2 -> 51.9 % there, 48.8 ->
49.4 % on ``synth_closed/val``. With the matches held fixed and before the depth step, the
cap took the two splits' drawers 48.2 -> 50.0 % and 46.2 -> 47.7 %, no cap 48.2 -> 51.0 %
and 46.2 -> 46.5 %; doors and lids widened too cost ``synth_v1/val`` A5 37.5 -> 36.8 %.

**A drawer's depth** (:func:`depth_from_body`): the camera sees a drawer's front and little
else of it, so its depth comes from the NPCS alone, and on the validation splits that was
9 / 12 cm off (medians; ``synth_v1`` / ``synth_closed``). But the object's points reach
behind the front (a cabinet's side or top), and a drawer runs most of its cabinet's depth:
the depth becomes the geometric mean of the aligned one and :data:`DRAWER_DEPTH_RATIO` times
that reach (the :data:`BODY_QUANTILE` of the points' depth behind the front), the front
staying where it is; a reach under :data:`MIN_BODY_M` (a front seen alone) leaves the drawer
as it is. The ratio is the median over matched drawers of the training split. On
``synth_v1/val`` drawers' mIoU 48.2 -> 50.2 % and A10 34.0 -> 38.0 % (their centres within
10 cm more often); on ``synth_closed/val`` 46.2 -> 48.8 % and 23.1 -> 25.0 %. With the
matches held fixed, drawers' mIoU on the two splits: the network's depth 48.2 / 46.2 %, the
reach times the ratio alone 49.8 / 48.6 %, the geometric mean 51.1 / 49.1 %, the arithmetic
mean 50.8 / 49.1 %, the smaller of the two 50.6 / 46.6 %, weights 0.3 / 0.7 toward the reach
(in the logarithm) 50.1 / 48.2 % and 51.2 / 49.7 %; equal weights, the one choice that needs
no fitting, are shipped.

Chosen on ``synth_v1/val`` (README, model card), with dense inference: the mounted parts
took R_e 12.4 -> 9.0 deg and A10 32.7 -> 40.0 % (with their 3 cm clustering radius); the
panels then R_e 8.9 -> 8.1 deg and A10 40.7 -> 41.6 % (drawers' A10 21 -> 29 %). A plane's
hypotheses are scored on :data:`PLANE_SCORE_POINTS` of its points (the same figures within
0.15 points, 7 ms less per view at 8192 points). The outline step (15 deg) then took R_e 8.3 ->
7.2 deg, A5 30.8 -> 35.6 % and A10 41.6 -> 43.0 %, and on ``synth_closed/val`` R_e 6.7 -> 6.3
deg, A5 23.5 -> 25.3 % and A10 30.7 -> 30.8 %. 30 deg was better on the first (A10 43.5 %)
and worse on the second (29.9 %: doors 57.1 -> 52.4 %), 10 deg worse on the first (41.8 %).
The centring (15 %) then took ``synth_v1/val``'s mIoU 48.8 -> 49.8 %, A5 36.0 -> 36.3 % and
A10 43.3 -> 43.6 %, and ``synth_closed/val``'s 47.5 -> 47.6 %, 26.5 -> 26.2 % and 32.0 ->
32.1 %. Moving the centre onto the span's middle in place of the least move gave the same
mIoU and A10, A5 36.2 % on ``synth_v1/val``, and moved a ground-truth door by 1 cm, its
points lying unevenly on it; tolerances of 10 / 20 / 30 % gave mIoU 50.3 / 50.3 / 50.4 %
against 50.4 % for 15 % on every second view of ``synth_v1/val`` (that middle-moving form).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from yoeo_robot.geometry import box_half_extents, dominant_plane
from yoeo_robot.parts import CLASS_IDS, SYMMETRY, PartEstimate
from yoeo_robot.segmentation.cluster import euclidean_clusters, min_area_rectangle

__all__ = [
    "BAR_GAP_M",
    "BODY_QUANTILE",
    "DISK_SPAN_FRACTION",
    "DRAWER_DEPTH_RATIO",
    "FACE_CLASSES",
    "FACE_REACH_M",
    "FRONT_QUANTILE",
    "GROW_M",
    "MAX_BACK_GAP_M",
    "MAX_OUTLINE_TURN_RAD",
    "MAX_PANEL_TURN_RAD",
    "MAX_SPAN_RATIO",
    "MIN_BODY_M",
    "MIN_FACE_POINTS",
    "MIN_PLANE_INLIERS",
    "MIN_TURN_RAD",
    "OUTLINE_SPAN_TOLERANCE",
    "PANEL_CLASSES",
    "PLANE_TOLERANCE_M",
    "centre_on_outline",
    "depth_from_body",
    "disk_span_fraction",
    "face_normal",
    "face_plane",
    "mount_on_face",
    "snap_to_outline",
    "split_on_face",
    "square_to_face",
]

FACE_CLASSES = ("line_fixed_handle", "round_fixed_handle", "slider_button", "hinge_knob")
"""The classes whose z axis is the outward normal of the face they stand on."""
MIN_TURN_RAD = np.deg2rad(2.0)
"""A face whose normal lies within this angle of the aligned z leaves the pose as aligned
(about what a plane through a few hundred noisy points is good to)."""
PANEL_CLASSES = ("hinge_door", "slider_drawer", "hinge_lid")
"""The classes whose z axis is the normal of their own main face."""
MAX_OUTLINE_TURN_RAD = np.deg2rad(15.0)
"""A panel turns about its z onto its outline's nearest side only within this angle."""
MAX_PANEL_TURN_RAD = np.deg2rad(30.0)
"""A panel's z is replaced by its plane's normal only within this angle of the network's."""
FACE_REACH_M = 0.04
"""How far beyond the part's largest half extent the face's points are taken [m]."""
PLANE_TOLERANCE_M = 0.005
"""RANSAC inlier distance of the face's plane [m]."""
MAX_BAR_TURN_RAD = np.deg2rad(15.0)
"""A line handle's x stays the network's (made normal to z) unless it is further than this
from the direction of the handle's bar."""
OUTLINE_SPAN_TOLERANCE = 0.15
"""A panel's points span its face whole along x (or y) when their span lies within this
fraction of its extent there."""
MAX_SPAN_RATIO = 1.6
"""A drawer whose points span more than 1 + :data:`OUTLINE_SPAN_TOLERANCE` times its box's
extent along x or y takes that span as its extent there, up to this many times the extent
(beyond it the points hold more than the drawer: a neighbour, a strip of frame)."""
OUTLINE_QUANTILE = 0.01
"""The span of a panel's points: from this quantile of a coordinate to 1 minus it."""


def disk_span_fraction(q: float) -> float:
    """The span between the ``q`` and ``1 - q`` quantiles of one coordinate of points spread
    evenly over a disk, as a fraction of its diameter (bisection on the disk's area beyond a
    chord: 0.934 for q = 0.01)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        u = (lo + hi) / 2.0
        beyond = 0.5 - (u * np.sqrt(1.0 - u * u) + np.arcsin(u)) / np.pi  # of the area
        lo, hi = (u, hi) if beyond > q else (lo, u)
    return (lo + hi) / 2.0


DISK_SPAN_FRACTION = disk_span_fraction(OUTLINE_QUANTILE)
"""A knob's span across its face (:data:`OUTLINE_QUANTILE` on either side) as a fraction
of its width: its box is the span divided by this."""
NEAR_SIDE_QUANTILE = 0.25
"""Across a line handle's bar, the span's end on the side that faces the camera is up to this
quantile of its points (:data:`OUTLINE_QUANTILE` on the other side): the sensor sees that
side of the bar at a slant, and its depth noise, along the rays, pushes half its points out
toward the camera, past the bar."""
FULL_SLANT = 0.5
"""... the whole of :data:`NEAR_SIDE_QUANTILE` where the unit direction from the camera to
the bar has at least this component across the bar (30 deg), in proportion below it (seen
along the face's normal, the side is not seen)."""
MIN_FACE_POINTS = 20
STANDOFF_M = 0.005
"""A mounted part's extents are read from its points at least this far off its face [m]."""
MIN_STANDOFF_POINTS = 5
SPLIT_LINK_M = 0.02
"""A knob's points standing off its face that lie within this distance of each other (in
the face's plane, chained) are one knob's (:func:`split_on_face`)."""
MAX_BACK_GAP_M = 0.03
"""The face's plane is a mounted part's back only when it lies at most this far behind the
back of the box its points span about the centre [m]."""
FRONT_QUANTILE = 0.9
"""A mounted part's box reaches from its face's plane to this quantile of its points' height
off the face (the 0.99 quantile of the other axes added the depth noise of its front)."""
GROW_M = 0.01
"""A round mounted part (knob, round handle, button) takes in the points standing off its face
within this margin of the box its own such points span, across the face and above its top
[m]."""
BAR_GAP_M = 0.01
"""A line handle's bar takes in the points standing off its face along the bar, beyond its
own points' span, up to the first gap this long [m]."""
BAR_REACH_M = 0.1
"""A line handle's bar takes in points up to this much further from its middle than the
face's reach: the network may have labelled a short stretch of a long bar, whose aligned
box then reaches far short of the bar's ends [m]."""
BAR_BAND_M = 0.005
"""... within the band its own points span across the bar and below their top, widened by
this margin [m]."""
DRAWER_DEPTH_RATIO = 0.74
"""A drawer's depth over the object's extent behind the drawer's front: the median over the
drawers matched on every eighth view of ``synth_v1/train`` (50 drawers; 0.53-0.92 on the
validation split, the 10-90 % range)."""
BODY_QUANTILE = 0.99
"""The object's extent behind a drawer's front: this quantile of its points' depth there."""
MIN_BODY_M = 0.05
"""Less than this behind a drawer's front (its frame and the depth noise of a front seen
alone) says nothing of the body's depth, and the drawer keeps its own [m]."""
MIN_PLANE_INLIERS = 10
PLANE_HYPOTHESES = 100
PLANE_SCORE_POINTS = 400


def face_plane(
    points: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray] | None:
    """Unit normal (3,) of the dominant plane of ``points`` (N,3), turned toward the origin
    (the camera), and the centre (3,) of its inliers; None when there are too few points or
    no plane holds enough of them."""
    if len(points) < MIN_FACE_POINTS:
        return None
    on_plane = dominant_plane(points, rng, PLANE_HYPOTHESES, PLANE_TOLERANCE_M, PLANE_SCORE_POINTS)
    if on_plane is None:
        return None
    face = points[on_plane]
    if len(face) < MIN_PLANE_INLIERS:
        return None
    centre = face.mean(axis=0)
    normal = np.linalg.eigh(np.cov((face - centre).T))[1][:, 0]
    return (-normal if np.dot(normal, -centre) < 0 else normal), centre


def _span(local: np.ndarray) -> np.ndarray:
    """(2, D): the :data:`OUTLINE_QUANTILE` and 1 minus it of each column of ``local``."""
    return np.quantile(local, [OUTLINE_QUANTILE, 1.0 - OUTLINE_QUANTILE], axis=0)


def face_normal(points: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """The normal of :func:`face_plane` alone."""
    plane = face_plane(points, rng)
    return None if plane is None else plane[0]


def _in_plane(v: np.ndarray, z: np.ndarray) -> np.ndarray | None:
    """``v`` made normal to the unit ``z`` and unit; None when it is (nearly) along ``z``."""
    v = v - np.dot(v, z) * z
    length = float(np.linalg.norm(v))
    return None if length < 1e-6 else v / length


def _span_facing(values: np.ndarray, view: float) -> tuple[float, float]:
    """The span of ``values`` (a coordinate across a bar) whose end on the camera's side is
    the quantile :data:`NEAR_SIDE_QUANTILE` scaled by ``|view| / FULL_SLANT`` (at most 1):
    ``view`` is the component across the bar of the unit direction from the camera to the
    bar, and the camera's side is the low end when it is positive, the high end otherwise."""
    far = OUTLINE_QUANTILE
    near = far + (NEAR_SIDE_QUANTILE - far) * min(1.0, abs(view) / FULL_SLANT)
    lo, hi = np.quantile(values, [near, 1.0 - far] if view > 0 else [far, 1.0 - near])
    return float(lo), float(hi)


def _reach(start: float, beyond: np.ndarray, gap: float) -> float:
    """How far the sorted distances ``beyond`` (>= 0, from ``start``) run on from ``start``
    before the first step longer than ``gap``: ``start`` plus the last one reached."""
    steps = np.diff(np.concatenate([[0.0], beyond]))
    stop = np.flatnonzero(steps > gap)
    count = int(stop[0]) if len(stop) else len(beyond)
    return start + (float(beyond[count - 1]) if count else 0.0)


def _grow_interval(values: np.ndarray, lo: float, hi: float, gap: float) -> tuple[float, float]:
    """``[lo, hi]`` widened over ``values`` beyond it on each side, up to the first gap
    between neighbouring values longer than ``gap``."""
    up = _reach(hi, np.sort(values[values > hi] - hi), gap)
    down = -_reach(-lo, np.sort(lo - values[values < lo]), gap)
    return down, up


def _standing_off(
    class_id: int, own_off: np.ndarray, others: np.ndarray, t: np.ndarray, R: np.ndarray
) -> np.ndarray:
    """Which of ``others`` (M,3), the points near a mounted part that stand off its face and
    are not its own, belong to it as well (module docstring): the part's box frame is
    ``R``, ``t``; ``own_off`` (K,3) are its own points standing off the face."""
    own = (own_off - t) @ R
    local = (others - t) @ R
    if class_id == CLASS_IDS["line_fixed_handle"]:
        lo, hi = _span(own)
        band = (local[:, 1] >= lo[1] - BAR_BAND_M) & (local[:, 1] <= hi[1] + BAR_BAND_M)
        band &= local[:, 2] <= hi[2] + BAR_BAND_M
        # the walk along the bar steps over its own points too: its span's ends are
        # quantiles, and its own points beyond them would read as a gap
        along = np.concatenate([local[band, 0], own[:, 0]])
        a, b = _grow_interval(along, float(lo[0]), float(hi[0]), BAR_GAP_M)
        return band & (local[:, 0] >= a) & (local[:, 0] <= b)
    if SYMMETRY.get(class_id) == "zinf":
        lo, hi = own.min(axis=0), own.max(axis=0)
        flat = local[:, :2]
        across = np.all((flat >= lo[:2] - GROW_M) & (flat <= hi[:2] + GROW_M), axis=1)
        return across & (local[:, 2] <= hi[2] + GROW_M)
    return np.zeros(len(others), bool)


def _face_around(
    part: PartEstimate, points: np.ndarray, sem_label: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None:
    """The face a mounted part stands on (module docstring): its outward normal, a point on
    it, which points are the part's own, every point's distance from the part's median point
    and the face's reach; None when no plane is found there."""
    index = np.asarray(part.point_index)
    member = np.zeros(len(points), bool)
    member[index] = True
    reach = 0.5 * float(np.max(part.extents)) + FACE_REACH_M
    distance = np.linalg.norm(points - np.median(points[index], axis=0), axis=1)
    near = distance < reach
    plane = face_plane(points[near & ~member & (sem_label != part.class_id)], rng)
    if plane is None:
        return None
    return plane[0], plane[1], member, distance, reach


def split_on_face(
    part: PartEstimate, points: np.ndarray, sem_label: np.ndarray, rng: np.random.Generator
) -> list[PartEstimate]:
    """``part`` (a knob) split into one part per blob of its points standing off its face,
    or ``[part]`` (module docstring). Each piece keeps the part's class, score, rotation and
    scale, takes the points nearest its blob in the face's plane and is centred on the blob;
    :func:`mount_on_face` then reads its box."""
    index = np.asarray(part.point_index)
    if len(index) < 2 * MIN_STANDOFF_POINTS:
        return [part]
    face = _face_around(part, points, sem_label, rng)
    if face is None:
        return [part]
    z, on_face = face[0], face[1]
    own = points[index]
    height = (own - on_face) @ z
    flat = own - np.outer(height, z)  # in the face's plane
    off = np.flatnonzero(height > STANDOFF_M)
    blob = euclidean_clusters(
        flat[off], radius_m=SPLIT_LINK_M, voxel_m=0.0, min_points=MIN_STANDOFF_POINTS
    )
    count = int(blob.max(initial=-1)) + 1  # blobs 0, 1, ... largest first; -1: too small
    if count < 2:
        return [part]
    centres = np.stack([flat[off[blob == k]].mean(axis=0) for k in range(count)])
    nearest = np.argmin(np.linalg.norm(flat[:, None, :] - centres[None], axis=2), axis=1)
    return [
        replace(part, t=own[off[blob == k]].mean(axis=0), point_index=index[nearest == k])
        for k in range(count)
    ]


def mount_on_face(
    part: PartEstimate,
    points: np.ndarray,
    sem_label: np.ndarray,
    npcs: np.ndarray,
    rng: np.random.Generator,
    extent_quantile: float = 0.99,
) -> PartEstimate:
    """``part`` with its rotation, centre and extents re-read from the face it stands on
    (module docstring); unchanged when no face is found. ``points`` (N,3) in the camera
    frame, ``sem_label`` (N,) and ``npcs`` (N,3) per point; ``part.point_index`` indexes them.
    """
    index = np.asarray(part.point_index)
    if len(index) < 3:
        return part
    class_id = int(part.class_id)
    line_handle = class_id == CLASS_IDS["line_fixed_handle"]
    round_part = SYMMETRY.get(class_id) == "zinf"
    own = points[index]
    face = _face_around(part, points, sem_label, rng)
    if face is None:
        return part
    z, on_face, member, distance, reach = face
    near = distance < reach
    x = _in_plane(np.asarray(part.R)[:, 0], z)
    along_bar = False
    if line_handle:
        flat = own - own.mean(axis=0)
        flat -= np.outer(flat @ z, z)
        bar = _in_plane(np.linalg.eigh(np.cov(flat.T))[1][:, 2], z)
        if bar is not None and (x is None or abs(np.dot(x, bar)) < np.cos(MAX_BAR_TURN_RAD)):
            x, along_bar = bar, True
    if x is None:
        return part
    aligned = not along_bar and np.dot(z, np.asarray(part.R)[:, 2]) > np.cos(MIN_TURN_RAD)
    if aligned:  # the face agrees with the alignment: its rotation and centre stay
        R, t = np.asarray(part.R), np.asarray(part.t)
    else:
        R = np.stack([x, np.cross(z, x), z], axis=1)
        t = np.median(own - float(part.scale) * npcs[index] @ R.T, axis=0)
    # the extents from the points standing off the face: the face's own points that the
    # clustering took in would widen the box across it; and those it missed, which stand
    # off the face beside the part, are taken in
    off = (own - on_face) @ z > STANDOFF_M
    kept = own
    if np.count_nonzero(off) >= MIN_STANDOFF_POINTS:
        if round_part and np.count_nonzero(off & near[index]) >= MIN_STANDOFF_POINTS:
            off &= near[index]  # a round part's own points beyond its face's reach are strays
        around = near
        if line_handle:  # its bar may run on beyond the reach
            around = distance < reach + BAR_REACH_M
        others = points[around & ~member]
        others = others[(others - on_face) @ z > STANDOFF_M]
        kept = np.concatenate([own[off], others[_standing_off(class_id, own[off], others, t, R)]])
    local = (kept - t) @ R
    half = box_half_extents(local, extent_quantile)
    shift = np.zeros(3)
    if line_handle or class_id == CLASS_IDS["hinge_knob"]:
        # a bar, or a knob's front, is seen whole across the face: its box holds the span of
        # its points
        # its points' span falls short of its edges: points spread evenly over a round face
        # span DISK_SPAN_FRACTION of its width, along a bar 1 - 2q of its length
        lo, hi = _span(local[:, :2])
        spanned = np.full(2, DISK_SPAN_FRACTION)
        if line_handle:
            view = t / max(float(np.linalg.norm(t)), 1e-9)  # the camera is at the origin
            # across the bar, the side seen at a slant
            lo[1], hi[1] = _span_facing(local[:, 1], float(view @ R[:, 1]))
            spanned = np.array([1.0 - 2.0 * OUTLINE_QUANTILE, 1.0])
        shift[:2], half[:2] = (lo + hi) / 2.0, (hi - lo) / 2.0 / spanned
    if round_part:  # round about z: as wide along y as along x
        half[:2] = float(np.mean(half[:2]))
    # the box stands on the face: its back on the face's plane, its front at the points'
    back = float((on_face - t) @ R[:, 2])
    front = float(np.quantile(local[:, 2], FRONT_QUANTILE))
    # a plane further behind than the points reach (a recessed panel's frame, the body
    # behind it) gives the axis, not the box's back
    if front > back >= -half[2] - MAX_BACK_GAP_M:
        shift[2], half[2] = (front + back) / 2.0, (front - back) / 2.0
    return replace(part, R=R, t=t + R @ shift, extents=2.0 * half).with_prior_joint()


def square_to_face(
    part: PartEstimate, points: np.ndarray, rng: np.random.Generator
) -> PartEstimate:
    """``part`` (a door, drawer or lid) with its z turned onto the normal of the dominant
    plane of its own points (module docstring); unchanged when there is no such plane or it
    lies further than :data:`MAX_PANEL_TURN_RAD` from the network's z."""
    index = np.asarray(part.point_index)
    R = np.asarray(part.R)
    z = face_normal(points[index], rng) if len(index) >= MIN_FACE_POINTS else None
    if z is None:
        return part
    if np.dot(z, R[:, 2]) < 0:
        z = -z
    if not np.cos(MAX_PANEL_TURN_RAD) <= np.dot(z, R[:, 2]) <= np.cos(MIN_TURN_RAD):
        return part
    x = _in_plane(R[:, 0], z)
    if x is None:
        return part
    return replace(part, R=np.stack([x, np.cross(z, x), z], axis=1)).with_prior_joint()


def snap_to_outline(part: PartEstimate, points: np.ndarray) -> PartEstimate:
    """``part`` (a door, drawer or lid) turned about its z onto the nearest side of the
    minimum-area rectangle around its points seen along z, when that side lies within
    :data:`MAX_OUTLINE_TURN_RAD` of its x and more than :data:`MIN_TURN_RAD` from it
    (module docstring); unchanged otherwise."""
    index = np.asarray(part.point_index)
    if len(index) < MIN_FACE_POINTS:
        return part
    R = np.asarray(part.R)
    local = (points[index] - np.asarray(part.t)) @ R
    # in [0, 90) deg; 0 when the points span no area, which leaves the part as it is
    _, _, angle = min_area_rectangle(local[:, :2])
    # the rectangle's sides nearest the box's x: at angle or angle - 90 deg
    turn = angle if angle <= np.pi / 4 else angle - np.pi / 2
    if not MIN_TURN_RAD <= abs(turn) <= MAX_OUTLINE_TURN_RAD:
        return part
    c, s = np.cos(turn), np.sin(turn)
    about_z = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return replace(part, R=R @ about_z).with_prior_joint()


def centre_on_outline(part: PartEstimate, points: np.ndarray, widen: bool = False) -> PartEstimate:
    """``part`` (a door, drawer or lid) moved along x and along y of its box, on each axis
    where its points' span agrees with its extent within :data:`OUTLINE_SPAN_TOLERANCE`
    (the face is seen whole across that axis): by the least move that puts the span inside
    the box, or onto the span's middle when the span is the longer. A box that already
    holds its points' span is left as it is (a ground-truth pose stays exact). With
    ``widen`` (a drawer), an axis whose span is longer than that, up to
    :data:`MAX_SPAN_RATIO` times the extent, takes the span as its extent, centred on it
    (module docstring)."""
    index = np.asarray(part.point_index)
    if len(index) < MIN_FACE_POINTS:
        return part
    R, t = np.asarray(part.R), np.asarray(part.t)
    lo, hi = _span((points[index] - t) @ R[:, :2])
    extents = np.asarray(part.extents, dtype=float)
    span, flat = hi - lo, extents[:2]
    whole = np.abs(span - flat) <= OUTLINE_SPAN_TOLERANCE * flat
    wide = widen & (span > (1.0 + OUTLINE_SPAN_TOLERANCE) * flat) & (span <= MAX_SPAN_RATIO * flat)
    # the least move that puts the span inside the box (none when it already is), or onto
    # the box's middle when the span is the longer (always, on a widened axis)
    inside = np.maximum(hi - flat / 2.0, 0.0) + np.minimum(lo + flat / 2.0, 0.0)
    shift = np.where(span >= flat, (lo + hi) / 2.0, inside)
    shift = np.where(whole | wide, shift, 0.0)
    if not np.any(wide) and not np.any(np.abs(shift) > 0.0):
        return part
    extents = np.concatenate([np.where(wide, span, flat), extents[2:]])
    return replace(part, t=t + R[:, :2] @ shift, extents=extents).with_prior_joint()


def depth_from_body(
    part: PartEstimate, points: np.ndarray, ratio: float = DRAWER_DEPTH_RATIO
) -> PartEstimate:
    """``part`` (a drawer) with its depth the geometric mean of its own and ``ratio`` times
    the object's extent behind its front, the front staying where it is (module docstring).
    ``points`` (N,3) are the object's; unchanged when they reach less than
    :data:`MIN_BODY_M` behind the front."""
    R, t = np.asarray(part.R), np.asarray(part.t)
    extents = np.asarray(part.extents, dtype=float).copy()
    z = R[:, 2]
    front = float(t @ z) + extents[2] / 2.0  # the front face is at z = +ez/2 (spec)
    behind = float(np.quantile(front - np.asarray(points) @ z, BODY_QUANTILE))
    if behind < MIN_BODY_M or extents[2] <= 0.0:
        return part
    depth = float(np.sqrt(extents[2] * ratio * behind))
    shift = (extents[2] - depth) / 2.0  # the box shrinks or grows behind its front
    extents[2] = depth
    return replace(part, t=t + shift * z, extents=extents).with_prior_joint()
