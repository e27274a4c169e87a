"""A bucket or basket handle (a bail) fitted to the object's points with the container as its
frame: the arch hangs from two pivots on opposite sides of the container, so the middle of
its pivot line stands on the container's vertical axis, a little under or over its rim.

The network's pose for a thin arch is often far off (it sees a few hundred points of a wire,
and splits them into several instances, each with its own guess), and its labels are loose:
they give the handle some of the rim and the wall, and leave out much of the arch. The
container's body (the points labelled as no part) is plainer: its top is the rim, and the
middle of its footprint seen from above is the axis the pivots hang on. With the pivots'
middle on that axis, two points of the arch fix the rest: the plane through them and that
middle holds the pivot line (its level direction), and the arch in it is the half-ellipse
centred there whose axes are the pivot line and its normal in the plane. So the fit is a
two-point RANSAC over a few pivot heights about the rim, on the points labelled handle or lid
and every point standing above the rim (only a handle stands there), then a least-squares
refit of the whole arch (its middle held near the axis) on the points on its curve.

Points on the rim's band count for little (:data:`RIM_WEIGHT`): a rim the network labelled
handle is a level ring of many points, around the same axis, that an arch fitted flat along
it would otherwise take. A level plane is never the arch's (a handle folded flat over the
opening is left to the network), and the arch must be a handle's size and shape.

Frames: points and the result in the base frame (z up), metres. The result is in the
hinge_handle's box frame: x along the pivot line, z from it toward the apex, the pivot line
on the box's bottom edge (the class prior's joint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yoeo_robot.parts import CLASS_IDS, PartEstimate

__all__ = ["ArchFit", "fit_arch", "rim_height"]

UP = np.array([0.0, 0.0, 1.0])
RIM_SLICE_M = 0.005
"""The body is cut into level slices this thick ..."""
RIM_CELL_M = 0.01
"""... each measured by the cells of this size it covers seen from above; the rim tops the
highest slice covering at least ..."""
RIM_SHARE = 0.5
"""... this share of what the slices typically cover (their 75th percentile): a wall's slice
runs around the whole body, while one through a handle the network left unlabelled (given
to the body) crosses it on a line or two."""
RIM_PERCENTILE = 99.0
"""The rim's height: this percentile of the heights of the body points up to that slice."""
ABOVE_RIM_M = 0.008
"""Points standing this far above the rim are candidates whatever their label."""
PIVOT_HEIGHTS_M = np.arange(-0.06, 0.0351, 0.005)
"""The pivot line's heights tried, from the rim: a bucket hangs its handle from ears under
its lip, a basket from posts over its walls."""
RIM_BAND_M = (-0.012, 0.006)
"""Points between these heights from the rim lie on its band ..."""
RIM_WEIGHT = 0.2
"""... and count this much toward an arch's support."""
PLANE_BAND_M = 0.008
"""A point within this of the arch's plane is in it (a flat strap stands up to 2.5 cm wide
across it; its near face is what the camera sees)."""
CURVE_BAND_M = 0.006
"""A point in the plane within this of the half-ellipse is on the arch."""
MAX_PLANE_TILT = 0.95
"""|normal . up| of the arch's plane stays below this: a handle folded flat lies on the rim
and its plane is not told from the rim's."""
SEMI_AXES_M = ((0.05, 0.40), (0.03, 0.40))
"""Plausible half-width (pivot to middle) and height of an arch [m]."""
ASPECT = (0.5, 1.3)
"""An arch stands this many times its half-width tall: a bail leaves a hand room under it,
and is about a half circle (a basket's at most a little taller)."""
MIN_SPAN = 0.5
"""The points on an arch's curve span at least this share of its height, from the pivots'
level up: a curve through the top of the arch alone (a handle folded flat, crossed by a
tilted plane) does not show where its pivots are."""
PIVOT_MARGIN_M = 0.01
"""The pivot line is placed this much under the fitted one (in the arch's plane, away from
the apex, which stays): the pivots' height is the least seen part of the fit (the legs' ends
hide behind the body or in its ears), and it errs both ways. A swing about a line a little
low sweeps a little more than asked (about 2 deg per cm for a 15 cm arch) and leaves the
true circle by a few millimetres; one about a line too high sweeps less than asked."""
HYPOTHESES = 400
"""Point pairs drawn per pivot height."""
MIN_POINTS = 30
"""Fewer candidate points than this are not fitted, and a fit holds at least this many on
its curve."""
MIN_BODY_POINTS = 50
"""Fewer body points than this place no rim or axis."""
CENTRE_PRIOR = 0.3
"""Weight (per square root of the points on the curve) of the refit's pull of the pivots'
middle toward the footprint's axis, per metre of offset against a point's metre of
misfit."""
_LOSS_SCALE_M = 0.004
"""Residual scale of the refit's robust loss."""


@dataclass(frozen=True)
class ArchFit:
    """What :func:`fit_arch` found: the part (None when no arch is kept), the number of
    points on its curve, why none was kept, and the indices (into the points given) of the
    points on the curve."""

    part: PartEstimate | None
    on_curve: int = 0
    reason: str = ""
    inliers: np.ndarray | None = None


@dataclass(frozen=True)
class _Arch:
    middle: np.ndarray  # the pivots' middle (3,)
    along: np.ndarray  # the pivot line, level (3,)
    rise: np.ndarray  # in the arch's plane, normal to the pivot line, up-going (3,)
    half_width: float
    height: float

    @property
    def normal(self) -> np.ndarray:
        return np.cross(self.along, self.rise)

    def on_curve(self, points: np.ndarray) -> np.ndarray:
        """(N,) mask of the ``points`` on this arch's curve."""
        arrays = (v[None] for v in (self.along, self.rise, self.normal))
        on, _ = _on_curves(points - self.middle, *arrays, self.half_width, self.height)
        return on[:, 0]


def _on_curves(q, along, rise, normal, half_width, height):
    """(N,K) mask of the points ``q`` (N,3, relative to the pivots' middle) on each of K
    arches (their directions (K,3) and semi-axes (K,)), and their heights from the pivot
    line in each arch's plane (N,K)."""
    x, y = q @ along.T, q @ rise.T
    radial = np.hypot(x / half_width, y / height)
    on = np.abs(radial - 1.0) * np.minimum(half_width, height) < CURVE_BAND_M
    on &= (np.abs(q @ normal.T) < PLANE_BAND_M) & (y > -CURVE_BAND_M)
    return on, y


def _sized(half_width: np.ndarray, height: np.ndarray) -> np.ndarray:
    (wa_lo, wa_hi), (h_lo, h_hi) = SEMI_AXES_M
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(half_width) & np.isfinite(height)
        ok &= (half_width > wa_lo) & (half_width < wa_hi) & (height > h_lo) & (height < h_hi)
        ok &= (height >= ASPECT[0] * half_width) & (height <= ASPECT[1] * half_width)
    return ok


def _hypotheses(q: np.ndarray, pairs: np.ndarray):
    """The arches through each pair of points ``q`` (relative to a pivots' middle): (along,
    rise, normal, half-width, height) of the pairs that give an arch-sized one, as arrays."""
    qi, qj = q[pairs[:, 0]], q[pairs[:, 1]]
    normal = np.cross(qi, qj)
    size = np.linalg.norm(normal, axis=1)
    keep = size > 1e-6
    normal = normal / np.maximum(size, 1e-12)[:, None]
    keep &= np.abs(normal[:, 2]) < MAX_PLANE_TILT
    along = np.cross(normal, UP)
    along /= np.maximum(np.linalg.norm(along, axis=1), 1e-12)[:, None]
    rise = np.cross(along, normal)
    rise *= np.where(rise[:, 2:3] < 0.0, -1.0, 1.0)
    normal = np.cross(along, rise)
    xi, yi = np.sum(qi * along, 1), np.sum(qi * rise, 1)
    xj, yj = np.sum(qj * along, 1), np.sum(qj * rise, 1)
    # x^2 / a^2 + y^2 / c^2 = 1 through both points, solved for 1/a^2 and 1/c^2
    det = xi**2 * yj**2 - xj**2 * yi**2
    with np.errstate(invalid="ignore", divide="ignore"):
        det = np.where(np.abs(det) > 1e-14, det, np.nan)
        half_width = 1.0 / np.sqrt((yj**2 - yi**2) / det)
        height = 1.0 / np.sqrt((xi**2 - xj**2) / det)
    keep &= (yi > 0.0) & (yj > 0.0) & _sized(half_width, height)
    return along[keep], rise[keep], normal[keep], half_width[keep], height[keep]


def _best_arch(
    cand: np.ndarray, axis_xy: np.ndarray, rim: float, rng: np.random.Generator, hypotheses: int
) -> _Arch | None:
    """The RANSAC arch with most (weighted) points of ``cand`` on its curve, its pivots'
    middle on the vertical through ``axis_xy`` at one of :data:`PIVOT_HEIGHTS_M` from
    ``rim``."""
    h = cand[:, 2] - rim
    weight = np.where((h > RIM_BAND_M[0]) & (h < RIM_BAND_M[1]), RIM_WEIGHT, 1.0)
    best, best_support = None, 0.0
    for dz in PIVOT_HEIGHTS_M:
        middle = np.array([axis_xy[0], axis_xy[1], rim + dz])
        q = cand - middle
        along, rise, normal, a, c = _hypotheses(q, rng.integers(0, len(cand), (hypotheses, 2)))
        if len(a) == 0:
            continue
        on, y = _on_curves(q, along, rise, normal, a, c)
        span = np.max(np.where(on, y, -np.inf), axis=0) - np.min(np.where(on, y, np.inf), axis=0)
        support = np.where(span >= MIN_SPAN * c, weight @ on, 0.0)
        k = int(np.argmax(support))
        if support[k] > best_support:
            best_support = float(support[k])
            best = _Arch(middle, along[k], rise[k], float(a[k]), float(c[k]))
    return best


def _refit(arch: _Arch, points: np.ndarray, axis_xy: np.ndarray) -> _Arch:
    """The arch refitted by robust least squares to ``points`` (those on its curve): its
    middle, pivot line's direction and height, lean and semi-axes; the middle held near the
    vertical through ``axis_xy`` (:data:`CENTRE_PRIOR`)."""
    from scipy.optimize import least_squares

    side = np.cross(UP, arch.along)  # level, normal to the pivot line

    def arch_of(x: np.ndarray) -> _Arch:
        cx, cy, cz, yaw, lean, a, c = x
        along = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        rise = np.cos(lean) * UP + np.sin(lean) * np.cross(UP, along)
        return _Arch(np.array([cx, cy, cz]), along, rise, float(a), float(c))

    prior = CENTRE_PRIOR * np.sqrt(len(points))

    def residuals(x: np.ndarray) -> np.ndarray:
        f = arch_of(x)
        q = points - f.middle
        radial = np.hypot(q @ f.along / f.half_width, q @ f.rise / f.height)
        return np.concatenate(
            [
                q @ f.normal,
                (radial - 1.0) * min(f.half_width, f.height),
                prior * (x[:2] - axis_xy),
            ]
        )

    x0 = np.array(
        [
            *arch.middle,
            np.arctan2(arch.along[1], arch.along[0]),
            np.arctan2(float(arch.rise @ side), float(arch.rise[2])),
            arch.half_width,
            arch.height,
        ]
    )
    x = least_squares(residuals, x0, loss="soft_l1", f_scale=_LOSS_SCALE_M).x
    return arch_of(x)


def rim_height(body: np.ndarray) -> float:
    """The height of the rim of a container whose body points (N,3, base frame) are given
    (:data:`RIM_SLICE_M` to :data:`RIM_PERCENTILE`)."""
    z = body[:, 2]
    level = np.floor((z - z.min()) / RIM_SLICE_M).astype(np.int64)
    ij = np.floor(body[:, :2] / RIM_CELL_M).astype(np.int64)
    ij -= ij.min(axis=0)
    cols = int(ij[:, 1].max()) + 1
    rows = int(ij[:, 0].max()) + 1
    cells = np.unique((level * rows + ij[:, 0]) * cols + ij[:, 1]) // (rows * cols)
    covered = np.bincount(cells, minlength=int(level.max()) + 1)
    enough = RIM_SHARE * np.percentile(covered[covered > 0], 75)
    top = int(np.flatnonzero(covered >= enough).max())
    return float(np.percentile(z[level <= top], RIM_PERCENTILE))


def fit_arch(
    points: np.ndarray,
    handle: np.ndarray,
    body: np.ndarray,
    *,
    score: float = 1.0,
    seed: int = 0,
    hypotheses: int = HYPOTHESES,
) -> ArchFit:
    """The bucket handle of the object whose points (N,3, base frame) are ``points``, of
    which ``handle`` (N, bool) are labelled handle or lid and ``body`` (N, bool) as no part,
    as a hinge_handle part with ``score`` (see the module docstring)."""
    from yoeo_robot.segmentation.tabletop import object_centre

    pts = np.asarray(points, dtype=float)
    handle, body = np.asarray(handle, dtype=bool), np.asarray(body, dtype=bool)
    if np.count_nonzero(body) < MIN_BODY_POINTS:
        return ArchFit(None, reason=f"{np.count_nonzero(body)} body points to place the pivots")
    rim = rim_height(pts[body])
    axis_xy = object_centre(pts[body & (pts[:, 2] < rim + 0.005)])[:2]
    index = np.flatnonzero(handle | (pts[:, 2] > rim + ABOVE_RIM_M))
    if len(index) < MIN_POINTS:
        return ArchFit(None, reason=f"{len(index)} handle points (need {MIN_POINTS})")
    cand = pts[index]
    arch = _best_arch(cand, axis_xy, rim, np.random.default_rng(seed), hypotheses)
    if arch is None:
        return ArchFit(None, reason="no arch-sized curve through the pivots' middle")
    on = arch.on_curve(cand)
    refit = _refit(arch, cand[on], axis_xy)
    sized = _sized(np.array(refit.half_width), np.array(refit.height))
    if sized and abs(float(refit.normal[2])) < MAX_PLANE_TILT:  # else it ran off: keep the fit
        on_refit = refit.on_curve(cand)
        if np.count_nonzero(on_refit) >= 0.9 * np.count_nonzero(on):
            arch, on = refit, on_refit
    count = int(np.count_nonzero(on))
    if count < MIN_POINTS:
        return ArchFit(None, count, f"{count} points on the best arch (need {MIN_POINTS})")
    offsets = np.abs((cand[on] - arch.middle) @ arch.normal)
    bar = float(np.clip(2.0 * np.percentile(offsets, 90), 0.004, 0.03))
    R = np.stack([arch.along, np.cross(arch.rise, arch.along), arch.rise], axis=1)
    height = arch.height + PIVOT_MARGIN_M
    extents = np.array([2.0 * arch.half_width, bar, height])
    part = PartEstimate(
        class_id=CLASS_IDS["hinge_handle"],
        score=float(score),
        R=R,
        t=arch.middle + arch.rise * (arch.height - height / 2.0),
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame="base",
    ).with_prior_joint()
    return ArchFit(part, count, "", index[on])
