"""A bucket or basket handle (a bail): its arch fitted to the object's points, and snapped.

The arch hangs from two pivots on opposite sides of the container, so the middle of its
pivot line stands on the container's vertical axis, a little under or over its rim. The
network's pose for a thin arch is often far off (a few hundred points of a wire, split into
several instances) and its labels are loose (they give the handle some of the rim and the
wall). The container's body is plainer: its top is the rim, and the middle of its footprint
is the axis the pivots hang on. With the pivots' middle on that axis, two points of the arch
fix the rest: :func:`fit_arch` is a two-point RANSAC over a few pivot heights about the rim
on the points labelled handle or lid and every point standing above the rim, then a robust
least-squares refit of the whole arch. Points on the rim's band count for little (a rim
labelled handle is a level ring an arch fitted flat along it would otherwise take); a level
plane is never the standing arch's.

A handle folded flat (:func:`fit_folded`) hangs from its pivots around the outside of a
round container, under its lip: a level half ring about the container's axis, outside the
rim's circle, whatever the network labelled its points. Near-circular, its arc alone does
not show where its pivots are; the ends of the arc the camera sees do: one is a pivot, the
other where the ring passes behind the container (or both are pivots), and the end on the
camera's side is a pivot. :func:`fit_arch` keeps the folded arch when it holds more points
than the standing one.

:class:`ArchSnap` snaps a network's handle instead: its pivot line levelled, its top onto
the top of its points in the arch's plane, and an arch shorter than its seen legs grown
down to them.

Frames: base frame (z up), metres. A part is in the hinge_handle's box frame: x along the
pivot line, z from it toward the apex, the pivot line on the box's bottom edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from yoeo_robot.geometry import wrap_to_pi
from yoeo_robot.partfit.geometry import align_axis, in_plane
from yoeo_robot.partfit.panels import SnapConfig, snap
from yoeo_robot.partfit.protocol import Fit, FitContext, Refinement
from yoeo_robot.parts import CLASS_IDS, PartEstimate
from yoeo_robot.segmentation.tabletop import object_centre

__all__ = [
    "ArchConfig",
    "ArchFit",
    "ArchSnap",
    "ArchSnapConfig",
    "FoldedConfig",
    "fit_arch",
    "fit_folded",
    "rim_height",
]

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ArchConfig:
    """:func:`fit_arch`: a bucket handle's arch from the object's points."""

    rim_slice_m: float = 0.005
    """The body is cut into level slices this thick [m] ..."""
    rim_cell_m: float = 0.01
    """... each measured by the cells of this size it covers seen from above [m] ..."""
    rim_share: float = 0.5
    """... the rim tops the highest slice covering this share of the slices' 75th percentile
    (a wall's slice runs around the body, an unlabelled handle's crosses it on a line)."""
    rim_percentile: float = 99.0
    """The rim's height: this percentile of the body points' heights up to that slice."""
    above_rim_m: float = 0.008
    """Points standing this far above the rim are candidates whatever their label [m]."""
    pivot_heights_m: tuple[float, float, float] = (-0.06, 0.0351, 0.005)
    """The pivot heights tried from the rim (start, stop, step): a bucket hangs its handle
    from ears under its lip, a basket from posts over its walls [m]."""
    rim_band_m: tuple[float, float] = (-0.012, 0.006)
    """Points between these heights from the rim lie on its band [m] ..."""
    rim_weight: float = 0.2
    """... and count this much toward an arch's support."""
    plane_band_m: float = 0.008
    """A point this close to the arch's plane is in it (a flat strap's near face) [m]."""
    curve_band_m: float = 0.006
    """A point in the plane this close to the half-ellipse is on the arch [m]."""
    max_plane_tilt: float = 0.95
    """|normal . up| of the arch's plane stays below this: a handle folded flat lies on the
    rim and its plane is not told from the rim's."""
    semi_axes_m: tuple[tuple[float, float], tuple[float, float]] = ((0.05, 0.40), (0.03, 0.40))
    """Plausible half-width (pivot to middle) and height of an arch [m]."""
    aspect: tuple[float, float] = (0.5, 1.3)
    """An arch stands this many times its half-width tall (a bail leaves a hand room)."""
    min_span: float = 0.5
    """The points on the curve span this share of its height from the pivots up: a curve
    through the top alone does not show where its pivots are."""
    pivot_margin_m: float = 0.01
    """The pivot line goes this much under the fitted one: its height is the least seen part
    of the fit, and a swing about a line a little low sweeps a little more than asked [m]."""
    hypotheses: int = 400
    """Point pairs drawn per pivot height."""
    min_points: int = 30
    """Fewer candidates are not fitted, and a fit holds at least this many on its curve."""
    min_body_points: int = 50
    """Fewer body points than this place no rim or axis."""
    centre_prior: float = 0.3
    """Weight (per square root of the curve's points) of the refit's pull of the pivots'
    middle toward the footprint's axis, per metre of offset against a metre of misfit."""
    loss_scale_m: float = 0.004
    """Residual scale of the refit's robust loss [m]."""
    footprint_band_m: float = 0.005
    """The body's footprint (its axis) is read from its points up to this above the rim [m]."""
    refit_keep: float = 0.9
    """The refit replaces the RANSAC arch only when it keeps this share of its points."""
    bar_m: tuple[float, float] = (0.004, 0.03)
    """The bar's thickness (twice the 90th percentile off the arch's plane) within this [m]."""


@dataclass(frozen=True)
class FoldedConfig:
    """:func:`fit_folded`: a bucket handle folded flat around a round container."""

    rim_band_m: tuple[float, float] = (-0.008, 0.004)
    """Body points between these heights from the rim trace its circle [m] ..."""
    rim_radius_m: tuple[float, float] = (0.04, 0.4)
    """... of a plausible radius [m] ..."""
    max_out_of_round: float = 0.1
    """... round: the points' median distance off the circle under this share of its radius
    (a basket's rectangle is not) ..."""
    lip_percentile: float = 90.0
    """... and the lip's radius this percentile of their distances from its centre."""
    radial_m: tuple[float, float] = (0.003, 0.15)
    """The ring's points stand this far outside the lip ... [m]"""
    depth_m: tuple[float, float] = (0.004, 0.075)
    """... this far under the rim (the pivots hang under the lip) ... [m]"""
    level_band_m: float = 0.015
    """... and within this of their median height (the ring is level) [m]."""
    min_span_deg: float = 60.0
    """The seen arc spans at least this about the axis, unbroken ..."""
    bin_deg: float = 10.0
    """... every one of its sectors this wide holding points (a standing arch's legs come
    under the lip on two short runs)."""
    end_percentile: float = 2.0
    """The arc's ends: this percentile of its points' bearings from either side."""
    refits: int = 4
    """Rounds of the half ellipse's least squares, each on the points within the curve band
    of the last."""


@dataclass(frozen=True)
class ArchFit:
    """What :func:`fit_arch` found: the part (None when no arch is kept), the number of
    points on its curve, why none was kept, the indices (into the points given) of the
    points on the curve, and whether it is folded flat (:func:`fit_folded`)."""

    part: PartEstimate | None
    on_curve: int = 0
    reason: str = ""
    inliers: np.ndarray | None = None
    folded: bool = False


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

    def on_curve(self, points: np.ndarray, config: ArchConfig) -> np.ndarray:
        """(N,) mask of the ``points`` on this arch's curve."""
        arrays = (v[None] for v in (self.along, self.rise, self.normal))
        on, _ = _on_curves(points - self.middle, *arrays, self.half_width, self.height, config)
        return on[:, 0]


def _on_curves(q, along, rise, normal, half_width, height, config: ArchConfig):
    """(N,K) mask of the points ``q`` (N,3, relative to the pivots' middle) on each of K
    arches (their directions (K,3) and semi-axes (K,)), and their heights from the pivot
    line in each arch's plane (N,K)."""
    x, y = q @ along.T, q @ rise.T
    radial = np.hypot(x / half_width, y / height)
    on = np.abs(radial - 1.0) * np.minimum(half_width, height) < config.curve_band_m
    on &= (np.abs(q @ normal.T) < config.plane_band_m) & (y > -config.curve_band_m)
    return on, y


def _sized(half_width: np.ndarray, height: np.ndarray, config: ArchConfig) -> np.ndarray:
    (wa_lo, wa_hi), (h_lo, h_hi) = config.semi_axes_m
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(half_width) & np.isfinite(height)
        ok &= (half_width > wa_lo) & (half_width < wa_hi) & (height > h_lo) & (height < h_hi)
        ok &= (height >= config.aspect[0] * half_width) & (height <= config.aspect[1] * half_width)
    return ok


def _hypotheses(q: np.ndarray, pairs: np.ndarray, config: ArchConfig):
    """The arches through each pair of points ``q`` (relative to a pivots' middle): (along,
    rise, normal, half-width, height) of the pairs that give an arch-sized one, as arrays."""
    qi, qj = q[pairs[:, 0]], q[pairs[:, 1]]
    normal = np.cross(qi, qj)
    size = np.linalg.norm(normal, axis=1)
    keep = size > 1e-6
    normal = normal / np.maximum(size, 1e-12)[:, None]
    keep &= np.abs(normal[:, 2]) < config.max_plane_tilt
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
    keep &= (yi > 0.0) & (yj > 0.0) & _sized(half_width, height, config)
    return along[keep], rise[keep], normal[keep], half_width[keep], height[keep]


def _best_arch(
    cand: np.ndarray,
    axis_xy: np.ndarray,
    rim: float,
    rng: np.random.Generator,
    hypotheses: int,
    config: ArchConfig,
) -> _Arch | None:
    """The RANSAC arch with most (weighted) points of ``cand`` on its curve, its pivots'
    middle on the vertical through ``axis_xy`` at one of ``pivot_heights_m`` from
    ``rim``."""
    h = cand[:, 2] - rim
    weight = np.where(
        (h > config.rim_band_m[0]) & (h < config.rim_band_m[1]), config.rim_weight, 1.0
    )
    best, best_support = None, 0.0
    for dz in np.arange(*config.pivot_heights_m):
        middle = np.array([axis_xy[0], axis_xy[1], rim + dz])
        q = cand - middle
        pairs = rng.integers(0, len(cand), (hypotheses, 2))
        along, rise, normal, a, c = _hypotheses(q, pairs, config)
        if len(a) == 0:
            continue
        on, y = _on_curves(q, along, rise, normal, a, c, config)
        span = np.max(np.where(on, y, -np.inf), axis=0) - np.min(np.where(on, y, np.inf), axis=0)
        support = np.where(span >= config.min_span * c, weight @ on, 0.0)
        k = int(np.argmax(support))
        if support[k] > best_support:
            best_support = float(support[k])
            best = _Arch(middle, along[k], rise[k], float(a[k]), float(c[k]))
    return best


def _refit(arch: _Arch, points: np.ndarray, axis_xy: np.ndarray, config: ArchConfig) -> _Arch:
    """The arch refitted by robust least squares to ``points`` (those on its curve): its
    middle, pivot line's direction and height, lean and semi-axes; the middle held near the
    vertical through ``axis_xy`` (``centre_prior``)."""
    side = np.cross(UP, arch.along)  # level, normal to the pivot line

    def arch_of(x: np.ndarray) -> _Arch:
        cx, cy, cz, yaw, lean, a, c = x
        along = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        rise = np.cos(lean) * UP + np.sin(lean) * np.cross(UP, along)
        return _Arch(np.array([cx, cy, cz]), along, rise, float(a), float(c))

    prior = config.centre_prior * np.sqrt(len(points))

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
    x = least_squares(residuals, x0, loss="soft_l1", f_scale=config.loss_scale_m).x
    return arch_of(x)


def rim_height(body: np.ndarray, config: ArchConfig = ArchConfig()) -> float:
    """The height of the rim of a container whose body points (N,3, base frame) are given
    (see :class:`ArchConfig`)."""
    z = body[:, 2]
    level = np.floor((z - z.min()) / config.rim_slice_m).astype(np.int64)
    ij = np.floor(body[:, :2] / config.rim_cell_m).astype(np.int64)
    ij -= ij.min(axis=0)
    cols = int(ij[:, 1].max()) + 1
    rows = int(ij[:, 0].max()) + 1
    cells = np.unique((level * rows + ij[:, 0]) * cols + ij[:, 1]) // (rows * cols)
    covered = np.bincount(cells, minlength=int(level.max()) + 1)
    enough = config.rim_share * np.percentile(covered[covered > 0], 75)
    top = int(np.flatnonzero(covered >= enough).max())
    return float(np.percentile(z[level <= top], config.rim_percentile))


def fit_arch(
    points: np.ndarray,
    handle: np.ndarray,
    body: np.ndarray,
    *,
    score: float = 1.0,
    seed: int = 0,
    hypotheses: int | None = None,
    camera: np.ndarray | None = None,
    config: ArchConfig = ArchConfig(),
    folded: FoldedConfig = FoldedConfig(),
) -> ArchFit:
    """The bucket handle of the object whose points (N,3, base frame) are ``points``, of
    which ``handle`` (N, bool) are labelled handle or lid and ``body`` (N, bool) as no part,
    as a hinge_handle part with ``score`` (see the module docstring): the standing arch, or,
    given the ``camera``'s position, the one folded flat when that holds more points."""
    pts = np.asarray(points, dtype=float)
    handle, body = np.asarray(handle, dtype=bool), np.asarray(body, dtype=bool)
    if np.count_nonzero(body) < config.min_body_points:
        return ArchFit(None, reason=f"{np.count_nonzero(body)} body points to place the pivots")
    standing = _fit_standing(pts, handle, body, score, seed, hypotheses, config)
    if camera is None:
        return standing
    flat = fit_folded(pts, body, camera, score=score, config=config, folded=folded)
    return flat if flat.on_curve > standing.on_curve else standing


def _fit_standing(
    pts: np.ndarray,
    handle: np.ndarray,
    body: np.ndarray,
    score: float,
    seed: int,
    hypotheses: int | None,
    config: ArchConfig,
) -> ArchFit:
    """:func:`fit_arch`'s standing arch."""
    rim = rim_height(pts[body], config)
    axis_xy = object_centre(pts[body & (pts[:, 2] < rim + config.footprint_band_m)])[:2]
    index = np.flatnonzero(handle | (pts[:, 2] > rim + config.above_rim_m))
    if len(index) < config.min_points:
        return ArchFit(None, reason=f"{len(index)} handle points (need {config.min_points})")
    cand = pts[index]
    rng = np.random.default_rng(seed)
    tries = config.hypotheses if hypotheses is None else hypotheses
    arch = _best_arch(cand, axis_xy, rim, rng, tries, config)
    if arch is None:
        return ArchFit(None, reason="no arch-sized curve through the pivots' middle")
    on = arch.on_curve(cand, config)
    refit = _refit(arch, cand[on], axis_xy, config)
    sized = _sized(np.array(refit.half_width), np.array(refit.height), config)
    if (
        sized and abs(float(refit.normal[2])) < config.max_plane_tilt
    ):  # else it ran off: keep the fit
        on_refit = refit.on_curve(cand, config)
        if np.count_nonzero(on_refit) >= config.refit_keep * np.count_nonzero(on):
            arch, on = refit, on_refit
    count = int(np.count_nonzero(on))
    if count < config.min_points:
        return ArchFit(None, count, f"{count} points on the best arch (need {config.min_points})")
    return ArchFit(_arch_part(arch, cand[on], score, config), count, "", index[on])


def _arch_part(arch: _Arch, on: np.ndarray, score: float, config: ArchConfig) -> PartEstimate:
    """The hinge_handle part of ``arch``, whose points on its curve are ``on``: its box from
    the pivot line (``pivot_margin_m`` beyond it) to the apex, the bar's thickness from the
    points' spread off the arch's plane."""
    offsets = np.abs((on - arch.middle) @ arch.normal)
    bar = float(np.clip(2.0 * np.percentile(offsets, 90), *config.bar_m))
    R = np.stack([arch.along, np.cross(arch.rise, arch.along), arch.rise], axis=1)
    height = arch.height + config.pivot_margin_m
    extents = np.array([2.0 * arch.half_width, bar, height])
    return PartEstimate(
        class_id=CLASS_IDS["hinge_handle"],
        score=float(score),
        R=R,
        t=arch.middle + arch.rise * (arch.height - height / 2.0),
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame="base",
    ).with_prior_joint()


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """The circle (centre (2,), radius) through points ``xy`` (M,2), algebraic least squares."""
    A = np.column_stack([2.0 * xy, np.ones(len(xy))])
    (cx, cy, k), *_ = np.linalg.lstsq(A, np.sum(xy**2, axis=1), rcond=None)
    centre = np.array([cx, cy])
    return centre, float(np.sqrt(max(k + centre @ centre, 0.0)))


def _longest_arc(q: np.ndarray, sector_deg: float) -> np.ndarray:
    """(M,) bool: the points ``q`` (M,2, about an axis) in the longest unbroken run of
    ``sector_deg`` sectors holding points (a ring's seen arc; stray points beyond a gap, or a
    standing arch's two legs, are not one run with it)."""
    n = round(360.0 / sector_deg)
    sector = np.floor(np.mod(np.arctan2(q[:, 1], q[:, 0]), 2.0 * np.pi) / np.radians(sector_deg))
    sector = sector.astype(np.int64) % n
    filled = np.bincount(sector, minlength=n) > 0
    if filled.all():
        return np.ones(len(q), dtype=bool)
    start = int(np.flatnonzero(~filled)[0])  # walk the circle from an empty sector
    best, best_start, run = 0, 0, 0
    for step in range(1, n + 1):
        k = (start + step) % n
        run = run + 1 if filled[k] else 0
        if run > best:
            best, best_start = run, (k - run + 1) % n
    chosen = (best_start + np.arange(best)) % n
    return np.isin(sector, chosen)


class _NoRing(Exception):
    """Why :func:`fit_folded` keeps no ring (and how many points lay on the last one)."""

    def __init__(self, reason: str, count: int = 0) -> None:
        super().__init__(reason)
        self.reason, self.count = reason, count


def fit_folded(
    points: np.ndarray,
    body: np.ndarray,
    camera: np.ndarray,
    *,
    score: float = 1.0,
    config: ArchConfig = ArchConfig(),
    folded: FoldedConfig = FoldedConfig(),
) -> ArchFit:
    """The bucket handle folded flat (see the module docstring) of the object whose points
    (N,3, base frame) are ``points``, ``body`` (N, bool) those labelled no part, seen from
    ``camera`` (3,): the rim's circle from the body's points under the rim; the ring's points
    outside it at one height under the rim, on their longest unbroken arc; the pivot at the
    arc's end on the camera's side, the fold a quarter turn from it toward the arc; the half
    ellipse's semi-axes by least squares."""
    pts = np.asarray(points, dtype=float)
    body = np.asarray(body, dtype=bool)
    if np.count_nonzero(body) < config.min_body_points:
        reason = f"{np.count_nonzero(body)} body points for the rim"
        return ArchFit(None, reason=reason, folded=True)
    below = pts[:, 2] - rim_height(pts[body], config)
    try:
        centre, lip = _rim_circle(pts[body & _within(below, folded.rim_band_m)], folded, config)
        index, height, ends = _ring(pts, below, centre, lip, folded, config)
        q = pts[index, :2] - centre
        rise = _fold(ends, np.asarray(camera, dtype=float)[:2] - centre)
        along = np.cross(UP, rise)
        a, c, keep = _half_ellipse(q @ along[:2], q @ rise[:2], folded, config)
    except _NoRing as no:
        return ArchFit(None, no.count, no.reason, folded=True)
    middle = np.array([centre[0], centre[1], height])
    part = _arch_part(_Arch(middle, along, rise, a, c), pts[index[keep]], score, config)
    return ArchFit(part, int(np.count_nonzero(keep)), "", index[keep], folded=True)


def _within(values: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    return (values > bounds[0]) & (values < bounds[1])


def _rim_circle(band: np.ndarray, f: FoldedConfig, config: ArchConfig) -> tuple[np.ndarray, float]:
    """The rim's centre (2,) and its lip's radius from the body's points on the rim's band
    (M,3); :class:`_NoRing` when too few or not round."""
    if len(band) < config.min_points:
        raise _NoRing("too few rim points for its circle")
    centre, radius = _circle(band[:, :2])
    distance = np.linalg.norm(band[:, :2] - centre, axis=1)
    off_round = float(np.median(np.abs(distance - radius)))
    if (
        not f.rim_radius_m[0] < radius < f.rim_radius_m[1]
        or off_round > f.max_out_of_round * radius
    ):
        raise _NoRing("the rim is not round")
    return centre, float(np.percentile(distance, f.lip_percentile))


def _ring(
    pts: np.ndarray,
    below: np.ndarray,
    centre: np.ndarray,
    lip: float,
    f: FoldedConfig,
    config: ArchConfig,
) -> tuple[np.ndarray, float, tuple[float, float, float]]:
    """Indices of the ring's points, its height and its arc's ends (:func:`_arc_ends`):
    outside the lip and under the rim (``below`` the points' heights from it), at their
    median height, on their longest unbroken arc about the axis; :class:`_NoRing` when
    there is no such arc ``min_span_deg`` long."""
    rho = np.linalg.norm(pts[:, :2] - centre, axis=1)
    cand = _within(rho - lip, f.radial_m) & _within(-below, f.depth_m)
    if np.count_nonzero(cand) < config.min_points:
        raise _NoRing("no ring outside the rim")
    height = float(np.median(pts[cand, 2]))
    index = np.flatnonzero(cand & (np.abs(pts[:, 2] - height) < f.level_band_m))
    index = index[_longest_arc(pts[index, :2] - centre, f.bin_deg)]
    ends = _arc_ends(pts[index, :2] - centre, f)
    if len(index) < config.min_points or ends[1] - ends[0] < np.radians(f.min_span_deg):
        raise _NoRing("no level arc outside the rim")
    return index, height, ends


def _arc_ends(q: np.ndarray, f: FoldedConfig) -> tuple[float, float, float]:
    """The ends of the arc of points ``q`` (M,2, about the axis) as bearings from their mean
    (``end_percentile`` from either side), and the mean bearing [rad]."""
    bearing = np.arctan2(q[:, 1], q[:, 0])
    mean = float(np.arctan2(np.mean(np.sin(bearing)), np.mean(np.cos(bearing))))
    lo, hi = np.percentile(wrap_to_pi(bearing - mean), [f.end_percentile, 100.0 - f.end_percentile])
    return float(lo), float(hi), mean


def _fold(ends: tuple[float, float, float], camera: np.ndarray) -> np.ndarray:
    """The level direction (3,) from the pivot line toward the apex of the ring whose arc
    has the ``ends`` of :func:`_arc_ends`, seen from ``camera`` (2, from the axis): the arc's
    end on the camera's side is a pivot, and the apex a quarter turn from it toward the
    arc."""
    lo, hi, mean = ends
    seen_from = float(np.arctan2(camera[1], camera[0]))
    if abs(wrap_to_pi(mean + lo - seen_from)) <= abs(wrap_to_pi(mean + hi - seen_from)):
        fold = mean + lo + np.pi / 2.0
    else:
        fold = mean + hi - np.pi / 2.0
    return np.array([np.cos(fold), np.sin(fold), 0.0])


def _half_ellipse(
    x: np.ndarray, y: np.ndarray, f: FoldedConfig, config: ArchConfig
) -> tuple[float, float, np.ndarray]:
    """Semi-axes along the pivot line and toward the apex of the half ellipse through the
    ring's points (``x`` along the pivot line, ``y`` toward the apex, from its middle), by
    least squares refitted on the points within the curve band of the last round, and the
    (M,) mask of those; :class:`_NoRing` when too few, not an ellipse or not a handle's size."""
    keep = y > -config.curve_band_m
    a = c = 0.0
    for _ in range(f.refits):
        if np.count_nonzero(keep) < config.min_points:
            raise _NoRing("too few points on the ring")
        (inv_a2, inv_c2), *_ = np.linalg.lstsq(
            np.column_stack([x[keep] ** 2, y[keep] ** 2]),
            np.ones(np.count_nonzero(keep)),
            rcond=None,
        )
        if inv_a2 <= 0.0 or inv_c2 <= 0.0:
            raise _NoRing("the ring is no half ellipse")
        a, c = float(1.0 / np.sqrt(inv_a2)), float(1.0 / np.sqrt(inv_c2))
        radial = np.hypot(x / a, y / c)
        keep = (np.abs(radial - 1.0) * min(a, c) < config.curve_band_m) & (y > -config.curve_band_m)
    count = int(np.count_nonzero(keep))
    if count < config.min_points:
        raise _NoRing("too few points on the ring", count)
    (wa_lo, wa_hi), (h_lo, h_hi) = config.semi_axes_m
    # (not the standing arch's aspect: folded round a small bucket's lip, a bail reaches
    # out as far from its pivot line as 1.4 times its half-width)
    if not (wa_lo < a < wa_hi and h_lo < c < h_hi):
        raise _NoRing("the ring is not a handle's size", count)
    return a, c, keep


@dataclass(frozen=True)
class ArchSnapConfig:
    """:class:`ArchSnap`: a network's bucket handle snapped onto its points."""

    snap: SnapConfig = field(default_factory=SnapConfig)
    """The snap's percentile, shift limit and turn limit."""
    band_m: float = 0.015
    """The handle's own points lie within this of the arch's plane beyond half the bar's
    thickness; the rim and wall points the network gives it lie further off [m]."""
    apex_share: float = 0.15
    """The middle of the arch: this share of its length on either side of x = 0."""
    min_apex_points: int = 5
    """Fewer points around the middle of the arch do not show its top."""
    max_growth: float = 0.5
    """The arch grows down to its legs' lowest points by at most this share of its height
    (lower points are more likely the bucket's)."""


@dataclass(frozen=True)
class ArchSnap:
    """Base stage: a bucket handle's pivot line levelled (a bucket on the table hangs its
    handle from level pivots), its top onto the top of its points in the arch's plane (the
    grasp goes there), its bottom grown down to its legs' lowest seen points."""

    config: ArchSnapConfig = field(default_factory=ArchSnapConfig)
    name: str = "arch top"

    def __call__(self, part: PartEstimate, context: FitContext) -> Fit:
        config = self.config
        snap_config = config.snap
        up = context.up

        def turn(R, t, half, pts):
            if up is not None:
                level = in_plane(R[:, 0], np.asarray(up, dtype=float) / np.linalg.norm(up))
                if level is not None:
                    angle = np.degrees(np.arccos(np.clip(level @ R[:, 0], -1.0, 1.0)))
                    if float(angle) <= snap_config.max_turn_deg:
                        R = align_axis(R, 0, level)
            return R, half, pts

        def place(local, half, extents, R, t):
            # only the points in the arch's plane show its top (rim and wall points the
            # network gave the handle stand beyond it when the arch leans over them)
            local = local[np.abs(local[:, 1]) <= half[1] + config.band_m]
            middle = np.abs(local[:, 0]) <= config.apex_share * 2.0 * half[0]
            if np.count_nonzero(middle) < config.min_apex_points:
                return Refinement(np.zeros(3), False, "the top of the arch is not seen")
            percentile = snap_config.percentile
            top = float(np.percentile(local[middle, 2], percentile))
            shift = np.zeros(3)
            shift[2] = top - half[2]
            # the pivots sit at the box's bottom, where the legs end: a box whose bottom
            # stands above the legs' lowest seen points is too short (a swing about it falls
            # short of the angle asked for); never shorter (the legs' ends hide in the ears)
            low = float(np.percentile(local[:, 2], 100.0 - percentile))
            grow = (top - low) - extents[2]
            grown = grow if 0.0 < grow <= config.max_growth * extents[2] else 0.0
            return shift, np.zeros(3, dtype=bool), grown

        return snap(part, context, snap_config, place=place, turn=turn)
