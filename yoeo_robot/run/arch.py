"""A bucket handle's arch fitted to the points the network labelled as handle (or as lid, a
handle leaning toward the camera often reads as one): its plane, then the half-ellipse in
that plane whose axes are the pivot line and its normal.

The network's pose for a thin arch is often far off (it sees a few hundred points of a wire,
and splits them into several instances, each with its own guess), while the arch's shape is
plain in the points: a curve in one plane, symmetric about the middle of its pivot line,
standing on it. A bucket on the table hangs its handle from level pivots, so the pivot line
is the plane's horizontal direction; in the plane, the arch is an axis-aligned ellipse
through both pivots, centred on the pivot line. Fitting it gives the pivot line (the joint)
and the apex (the grasp) from every point of the arch at once, even where the network got
the pose wrong, and the legs' hidden ends do not matter.

Both fits are RANSAC (fixed seed) with a least-squares refit on the inliers; the three
distinct planes through most points are tried (the network also gives the handle patches of
the bucket's wall, some holding more points than the arch), and the arch with most points
on its curve is kept. It is kept only when the arch is plainly seen: most points in the plane
above the pivot line lie on the curve, the curve's points run over its top and down a leg
to 3/4 of its height (or, when no plane holds such an arch, to half of it: the legs are
often hidden), its size is a handle's, and the plane through its own points is not level (a
handle folded over the rim). Otherwise nothing is returned and the network's estimates are
used as before.

Frames: points and the result in the base frame (``up`` the world's up), metres. The result
is in the hinge_handle's box frame: x along the pivot line, z from it toward the apex, the
pivot line on the box's bottom edge (the class prior's joint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from yoeo_robot.geometry import plane_hypotheses
from yoeo_robot.parts import CLASS_IDS, PartEstimate

__all__ = ["ArchFit", "fit_arch"]

PLANE_BAND_M = 0.008
"""A point within this of the arch's plane is in it (a flat strap stands up to 2.5 cm wide
across it; its near face is what the camera sees)."""
MAX_PLANE_TILT = 0.95
"""|normal . up| of the arch's plane stays below this: a handle folded flat lies on the rim
and its plane is not told from the rim's; a plane this level is not taken."""
CURVE_BAND_M = 0.006
"""A point within this of the fitted ellipse is on the arch."""
MIN_ON_CURVE = 0.6
"""Share of the in-plane points above the pivot line that must lie on the fitted curve ..."""
BELOW_PIVOTS_M = 0.02
"""... counting those down to this below it (the legs' ends)."""
SEMI_AXES_M = ((0.05, 0.40), (0.03, 0.40))
"""Plausible half-width (pivot to middle) and height of an arch [m]."""
HEIGHT_SPAN = (0.75, 1.3)
"""The curve's points span this share of its height (from the pivots' level to the apex) ..."""
SHORT_SPAN = 0.5
"""... or, when no arch in any plane passes that, this share, with at least
:data:`SHORT_MIN_POINTS` on the curve: legs hidden behind the bucket or in its ears leave
only the top of the arch seen, whose curve still puts the apex right (and the pivots, if
anything, low: a swing about a lower pivot sweeps more than asked, not less)."""
SHORT_MIN_POINTS = 60
MAX_ASPECT = 1.3
"""An arch stands at most this many times its half-width tall (a bucket's bail is about a
half circle, a basket's handle at most a little taller): a free ellipse through the top and
one leg of an arch is otherwise often drawn far taller than the arch, its pivots far below."""
PLANES = 3
"""Distinct candidate planes tried, the one through most points first; the arch kept is the
one with most points on its curve."""
DISTINCT_OVERLAP = 0.5
"""A candidate plane sharing more than this share of its points with one kept is not distinct."""
MIN_POINTS = 40
"""Fewer handle points than this are not fitted."""
_SECTORS = 6
"""The half-ellipse is cut into this many equal angular sectors (pivot to pivot)."""
MIN_SECTORS = 4
"""At least this many sectors, one of the outermost (a leg, down to the pivots' level) among
them, hold three or more points of the curve; the ellipse's symmetry gives the other leg
(the bucket often hides one)."""


@dataclass(frozen=True)
class ArchFit:
    """What :func:`fit_arch` found: the part (None when the fit is not kept), the number of
    points on the curve, why it was not kept (or why it is ``short``: kept with only the top
    of the arch seen, :data:`SHORT_SPAN`), and the indices (into the points given) of the
    points on the curve."""

    part: PartEstimate | None
    on_curve: int = 0
    reason: str = ""
    inliers: np.ndarray | None = None
    short: bool = False


def _least_squares_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit normal, centre) of the least-squares plane through ``points`` (M >= 3, 3): the
    direction of least variance about their mean."""
    centre = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - centre).T))
    return vectors[:, 0], centre


def _planes(
    points: np.ndarray, up: np.ndarray, rng: np.random.Generator, hypotheses: int, count: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(normal, point on it) of up to ``count`` distinct planes that are not near level, the
    one through most points first, each refitted by least squares on its inliers."""
    n = len(points)
    normals, p0 = plane_hypotheses(points, rng, hypotheses)
    level = np.abs(normals @ up) <= MAX_PLANE_TILT
    normals, p0 = normals[level], p0[level]
    if len(normals) == 0:
        return []
    dist = np.abs(np.einsum("hk,nk->hn", normals, points) - np.sum(normals * p0, axis=1)[:, None])
    inlying = dist < PLANE_BAND_M
    order = np.argsort(-np.count_nonzero(inlying, axis=1), kind="stable")
    out: list[tuple[np.ndarray, np.ndarray]] = []
    taken = np.zeros(n, dtype=bool)
    for h in order:
        if len(out) == count:
            break
        mask = inlying[h]
        if np.count_nonzero(mask & taken) > DISTINCT_OVERLAP * np.count_nonzero(mask):
            continue  # much the same points as a plane already kept
        normal, origin = normals[h], p0[h]
        if np.count_nonzero(mask) >= 3:
            refit, centre = _least_squares_plane(points[mask])
            if abs(float(refit @ up)) <= MAX_PLANE_TILT:
                normal = refit * (1.0 if float(refit @ normal) >= 0.0 else -1.0)
                origin = centre
        out.append((normal, origin))
        taken |= mask
    return out


def _conics(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Axis-aligned ellipses ``(a0, b0, A, C)`` (K,4) through sample sets a, b (K,S) by
    least squares on ``A a^2 + C b^2 + D a + E b + F = 0``; NaN rows where it is no ellipse."""
    design = np.stack([a * a, b * b, a, b, np.ones_like(a)], axis=-1)  # (K,S,5)
    scale = np.maximum(np.std(design, axis=1, keepdims=True), 1e-9)
    scale[..., -1] = 1.0
    _, _, vt = np.linalg.svd(design / scale, full_matrices=False)
    coef = vt[:, -1, :] / scale[:, 0, :]
    qa, qc, qd, qe, qf = coef.T
    out = np.full((len(coef), 4), np.nan)
    good = qa * qc > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        a0 = -qd / (2 * qa)
        b0 = -qe / (2 * qc)
        k = qa * a0 * a0 + qc * b0 * b0 - qf
        sa, sc = k / qa, k / qc
    good &= (sa > 0) & (sc > 0)
    out[good] = np.stack([a0, b0, np.sqrt(np.abs(sa)), np.sqrt(np.abs(sc))], axis=1)[good]
    return out


def _on_curve(a: np.ndarray, b: np.ndarray, conics: np.ndarray) -> np.ndarray:
    """(K,N) mask of the points within CURVE_BAND_M of each ellipse's upper half."""
    a0, b0, sa, sc = (conics[:, i : i + 1] for i in range(4))
    radial = np.hypot((a[None] - a0) / sa, (b[None] - b0) / sc)
    near = np.abs(radial - 1.0) * np.minimum(sa, sc) < CURVE_BAND_M
    return near & (b[None] > b0 - CURVE_BAND_M)


def fit_arch(
    points: np.ndarray,
    up: np.ndarray,
    *,
    score: float = 1.0,
    seed: int = 0,
    hypotheses: int = 300,
    planes: int = PLANES,
) -> ArchFit:
    """The bucket handle whose arch runs through ``points`` (M,3), those labelled as handle
    (base frame), as a hinge_handle part with ``score`` (see the module docstring)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < MIN_POINTS:
        return ArchFit(None, reason=f"{len(pts)} handle points (need {MIN_POINTS})")
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    rng = np.random.default_rng(seed)
    found = _planes(pts, up, rng, hypotheses, planes)
    if not found:
        return ArchFit(None, reason="no plane of the arch")
    fits = [_in_plane(pts, normal, origin, up, rng, hypotheses, score) for normal, origin in found]
    kept = [f for f in fits if f.part is not None and not f.short]
    if not kept:  # only the top of the arch seen: the best such fit
        kept = [f for f in fits if f.part is not None]
    if kept:
        return max(kept, key=lambda f: f.on_curve)
    return next(f for f in fits if f.part is None)


def _sized(conics: np.ndarray) -> np.ndarray:
    """(K,) mask of the ellipses (K,4) of an arch's size and shape (:data:`SEMI_AXES_M`,
    :data:`MAX_ASPECT`)."""
    (wa_lo, wa_hi), (h_lo, h_hi) = SEMI_AXES_M
    with np.errstate(invalid="ignore"):
        sized = np.all(np.isfinite(conics), axis=1)
        sized &= (conics[:, 2] > wa_lo) & (conics[:, 2] < wa_hi)
        sized &= (conics[:, 3] > h_lo) & (conics[:, 3] < h_hi)
        sized &= conics[:, 3] <= MAX_ASPECT * conics[:, 2]
    return sized


def _ransac_conic(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, hypotheses: int):
    """(conic, on-curve mask) of the arch-sized ellipse through most in-plane points a, b by
    RANSAC (:func:`_conics` on 6-point samples) and a least-squares refit on the inliers, or
    the reason there is none."""
    samples = rng.integers(0, len(a), size=(hypotheses, 6))
    conics = _conics(a[samples], b[samples])
    sized = _sized(conics)
    if not np.any(sized):
        return "no arch-sized curve in the plane"
    conics = conics[sized]
    best = int(np.argmax(np.count_nonzero(_on_curve(a, b, conics), axis=1)))
    conic = conics[best]
    on = _on_curve(a, b, conic[None])[0]
    if np.count_nonzero(on) < MIN_POINTS // 2:
        return "too few points on any curve"
    refit = _conics(a[on][None], b[on][None])[0]
    if _sized(refit[None])[0]:  # the refit keeps to an arch's size and shape too
        on_refit = _on_curve(a, b, refit[None])[0]
        if np.count_nonzero(on_refit) >= np.count_nonzero(on):
            conic, on = refit, on_refit
    return conic, on


def _rejected(
    conic: np.ndarray, on: np.ndarray, a: np.ndarray, b: np.ndarray, min_span: float
) -> str:
    """Why the ellipse ``conic`` with on-curve mask ``on`` is not a plainly seen arch ("" when
    it is), its points spanning at least ``min_span`` of its height; its size and shape are
    already an arch's (:func:`_ransac_conic`)."""
    a0, b0, half_width, arch_height = (float(v) for v in conic)
    # the arch stands on its pivot line: the plane's points below it (a bucket's wall, which
    # a leaning arch's plane cuts in a hanging curve under the rim) are not the arch's
    above = b >= b0 - BELOW_PIVOTS_M
    share = int(np.count_nonzero(on & above)) / max(1, int(np.count_nonzero(above)))
    if share < MIN_ON_CURVE:
        return f"{share:.0%} of the plane's points above the pivots on the curve"
    da, db = a[on] - a0, b[on] - b0
    span = float(db.max() - db.min()) / arch_height
    if not min_span <= span <= HEIGHT_SPAN[1]:
        return f"the curve's points span {span:.2f} of its height"
    angle = np.arctan2(db / arch_height, da / half_width)
    counts = np.histogram(angle, bins=_SECTORS, range=(0.0, np.pi))[0]
    if max(counts[0], counts[-1]) < 3 or np.count_nonzero(counts >= 3) < MIN_SECTORS:
        return "the arch is not seen down a leg and over its top"
    return ""


def _in_plane(
    pts: np.ndarray,
    normal: np.ndarray,
    origin: np.ndarray,
    up: np.ndarray,
    rng: np.random.Generator,
    hypotheses: int,
    score: float,
) -> ArchFit:
    """The arch in the plane through ``origin`` normal to ``normal`` (see :func:`fit_arch`)."""
    along = np.cross(normal, up)
    along /= np.linalg.norm(along)  # the pivot line: level, in the plane
    height = np.cross(along, normal)
    if float(height @ up) < 0.0:
        height = -height  # from the pivots toward the apex: a resting handle's apex is higher
    plane_index = np.flatnonzero(np.abs((pts - origin) @ normal) < PLANE_BAND_M)
    in_plane = pts[plane_index]
    if len(in_plane) < MIN_POINTS:
        return ArchFit(None, reason=f"{len(in_plane)} points in the arch's plane")
    a = (in_plane - origin) @ along
    b = (in_plane - origin) @ height
    found = _ransac_conic(a, b, rng, hypotheses)
    if isinstance(found, str):
        return ArchFit(None, reason=found)
    conic, on = found
    why = _rejected(conic, on, a, b, HEIGHT_SPAN[0])
    short = bool(why) and not _rejected(conic, on, a, b, SHORT_SPAN)
    if why and not (short and np.count_nonzero(on) >= SHORT_MIN_POINTS):
        return ArchFit(None, int(np.count_nonzero(on)), why)
    # a plane through a strip of an arch folded nearly flat can hold an arch-like curve; the
    # plane through the curve's own points then shows the arch lying level
    if abs(float(_least_squares_plane(in_plane[on])[0] @ up)) > MAX_PLANE_TILT:
        return ArchFit(None, int(np.count_nonzero(on)), "the arch lies nearly level")
    a0, b0, half_width, arch_height = (float(v) for v in conic)
    offsets = np.abs((in_plane[on] - origin) @ normal)
    bar = float(np.clip(2.0 * np.percentile(offsets, 90), 0.004, 0.03))
    pivot_mid = origin + a0 * along + b0 * height
    R = np.stack([along, np.cross(height, along), height], axis=1)
    extents = np.array([2.0 * half_width, bar, arch_height])
    part = PartEstimate(
        class_id=CLASS_IDS["hinge_handle"],
        score=float(score),
        R=R,
        t=pivot_mid + height * arch_height / 2.0,
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        frame="base",
    ).with_prior_joint()
    return ArchFit(part, int(np.count_nonzero(on)), why, plane_index[on], short=short)
