"""Depth sensor noise applied to a clean depth image (the observed points only).

The model follows what structured-light and active-stereo tabletop sensors show:
- axial Gaussian noise whose standard deviation grows with depth squared,
- quantisation of disparity (sub-pixel steps of the stereo matcher) and of the depth unit,
- missing returns where the surface is seen at a grazing angle, and in random blobs and
  single pixels (dark or shiny material),
- flying pixels at depth discontinuities: a depth mixed between the foreground and the
  background surface.
Labels are never derived from the noisy depth; see :mod:`yoeo_robot.synth.render`.

:class:`StereoNoise` is a second sensor, an active-stereo camera of the RealSense D4xx
class (depth computed from a left/right infrared pair, the left imager being the camera):
- disparity noise (a sub-pixel matching error) and disparity quantisation, so the depth
  error grows with z^2 (``dz = z^2 * dd / (fx * baseline)``),
- speckle: a spatially correlated disparity error over patches of a few pixels, and small
  islands of wrong disparity where the matcher locked onto the wrong pattern,
- holes along depth edges (the matching window straddles two depths and fails the
  left-right check),
- IR shadow: background beside the left side of a near object is hidden from the right
  imager by that object, so it has no depth (a band as wide as the disparity difference),
- missing returns at grazing angles and in random pixels, and a minimum range.
:data:`SENSORS` names the choices of ``yoeo-robot synth --sensor``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from yoeo_robot.errors import InputError

__all__ = [
    "SENSORS",
    "DepthNoise",
    "NoisyDepth",
    "StereoNoise",
    "apply_depth_noise",
    "apply_stereo_noise",
    "ir_shadow",
]

SENSORS = ("classic", "stereo", "mix")
"""Sensor choices of a synthetic dataset: ``classic`` (:class:`DepthNoise`, what the
shipped checkpoint was trained on), ``stereo`` (:class:`StereoNoise`) or ``mix`` (each view
one of the two, at even odds)."""


def _check_sensor_fields(model, name: str) -> None:
    """What every sensor model's fields must be: each finite and >= 0, the grazing ramp
    rising (unless it starts at 90 deg: off) and the range not empty; :class:`InputError`
    naming ``name.field``."""
    for f in fields(model):
        value = float(getattr(model, f.name))
        if not np.isfinite(value) or value < 0:
            raise InputError(f"must be finite and >= 0, got {value}", key=f"{name}.{f.name}")
    if model.grazing_full_deg <= model.grazing_start_deg and model.grazing_start_deg < 90:
        raise InputError("must exceed grazing_start_deg", key=f"{name}.grazing_full_deg")
    if model.max_range_m <= model.min_range_m:
        raise InputError("must exceed min_range_m", key=f"{name}.max_range_m")


@dataclass(frozen=True)
class DepthNoise:
    """Parameters of the depth noise model (all lengths in metres).

    sigma(z) = ``sigma_base_m`` + ``sigma_quadratic_per_m`` * z^2 [m].
    Disparity d = fx * ``baseline_m`` / z is rounded to ``disparity_step_px`` [px]
    (0 turns it off), then depth to ``depth_unit_m`` (0 turns it off).
    Returns vanish with a probability rising linearly from 0 at ``grazing_start_deg`` to
    1 at ``grazing_full_deg`` (angle between the ray and the surface normal).
    ``blob_dropout_fraction`` of the pixels vanish in smooth random blobs and each pixel
    with ``pixel_dropout_prob``. A pixel whose 4-neighbour depth differs by more than
    ``edge_threshold_m`` becomes a flying pixel with ``flying_pixel_prob``.
    Depth outside [``min_range_m``, ``max_range_m``] is not returned.
    """

    sigma_base_m: float = 0.0008
    sigma_quadratic_per_m: float = 0.0015
    baseline_m: float = 0.05
    disparity_step_px: float = 1.0 / 16.0
    depth_unit_m: float = 0.001
    grazing_start_deg: float = 72.0
    grazing_full_deg: float = 86.0
    blob_dropout_fraction: float = 0.01
    pixel_dropout_prob: float = 0.002
    flying_pixel_prob: float = 0.5
    edge_threshold_m: float = 0.02
    min_range_m: float = 0.15
    max_range_m: float = 4.0

    def __post_init__(self) -> None:
        _check_sensor_fields(self, "DepthNoise")

    @classmethod
    def none(cls) -> DepthNoise:
        """No noise at all: the observed depth is the exact ray hit (range limits kept)."""
        return cls(
            sigma_base_m=0.0,
            sigma_quadratic_per_m=0.0,
            disparity_step_px=0.0,
            depth_unit_m=0.0,
            grazing_start_deg=90.0,
            grazing_full_deg=90.0,
            blob_dropout_fraction=0.0,
            pixel_dropout_prob=0.0,
            flying_pixel_prob=0.0,
            min_range_m=0.0,
            max_range_m=1e9,
        )

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class NoisyDepth:
    """Result of :func:`apply_depth_noise`: depth (H,W) [m, 0 = no return] and flying mask."""

    depth_m: np.ndarray
    flying: np.ndarray


def _blob_mask(shape: tuple[int, int], fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Smooth random blobs covering about ``fraction`` of the image."""
    h, w = shape
    cell = 12
    gh, gw = h // cell + 2, w // cell + 2
    coarse = rng.random((gh, gw))
    # Bilinear upsampling of the coarse field gives blob-shaped regions.
    ys = np.arange(h) / cell
    xs = np.arange(w) / cell
    y0 = ys.astype(int)
    x0 = xs.astype(int)
    fy = (ys - y0)[:, None]
    fx = (xs - x0)[None, :]
    f00 = coarse[y0][:, x0]
    f01 = coarse[y0][:, x0 + 1]
    f10 = coarse[y0 + 1][:, x0]
    f11 = coarse[y0 + 1][:, x0 + 1]
    field = (f00 * (1 - fx) + f01 * fx) * (1 - fy) + (f10 * (1 - fx) + f11 * fx) * fy
    threshold = np.quantile(field, 1.0 - fraction)
    return field > threshold


def apply_depth_noise(
    depth_clean_m: np.ndarray,
    incidence_cos: np.ndarray,
    fx: float,
    noise: DepthNoise,
    rng: np.random.Generator,
) -> NoisyDepth:
    """Noisy depth from a clean depth image (H,W) [m, 0 = no hit].

    ``incidence_cos`` (H,W) is |cos| of the angle between each ray and the surface normal;
    ``fx`` the focal length [px] (for disparity quantisation).
    """
    clean = np.asarray(depth_clean_m, dtype=np.float64)
    hit = clean > 0
    z = clean.copy()
    flying = np.zeros(clean.shape, dtype=bool)

    if noise.flying_pixel_prob > 0:
        best_diff = np.zeros_like(clean)
        best_other = np.zeros_like(clean)
        padded = np.pad(clean, 1, mode="edge")
        h, w = clean.shape
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            other = padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
            diff = np.where((other > 0) & hit, np.abs(other - clean), 0.0)
            better = diff > best_diff
            best_diff = np.where(better, diff, best_diff)
            best_other = np.where(better, other, best_other)
        edge = best_diff > noise.edge_threshold_m
        flying = edge & (rng.random(clean.shape) < noise.flying_pixel_prob)
        alpha = rng.uniform(0.1, 0.9, size=clean.shape)
        z = np.where(flying, alpha * clean + (1 - alpha) * best_other, z)

    sigma = noise.sigma_base_m + noise.sigma_quadratic_per_m * z**2
    if np.any(sigma > 0):
        z = z + rng.standard_normal(z.shape) * sigma
    if noise.disparity_step_px > 0 and noise.baseline_m > 0:
        fb = fx * noise.baseline_m
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = np.where(z > 0, fb / z, 0.0)
            disparity = np.round(disparity / noise.disparity_step_px) * noise.disparity_step_px
            z = np.where(disparity > 0, fb / disparity, 0.0)
    if noise.depth_unit_m > 0:
        z = np.round(z / noise.depth_unit_m) * noise.depth_unit_m

    keep = hit.copy()
    if noise.grazing_start_deg < 90.0:
        angle = np.degrees(np.arccos(np.clip(incidence_cos, 0.0, 1.0)))
        span = max(noise.grazing_full_deg - noise.grazing_start_deg, 1e-9)
        p_drop = np.clip((angle - noise.grazing_start_deg) / span, 0.0, 1.0)
        keep &= rng.random(clean.shape) >= p_drop
    if noise.blob_dropout_fraction > 0:
        keep &= ~_blob_mask(clean.shape, noise.blob_dropout_fraction, rng)
    if noise.pixel_dropout_prob > 0:
        keep &= rng.random(clean.shape) >= noise.pixel_dropout_prob
    keep &= (z >= noise.min_range_m) & (z <= noise.max_range_m)
    depth = np.where(keep, z, 0.0).astype(np.float32)
    return NoisyDepth(depth_m=depth, flying=flying & keep)


@dataclass(frozen=True)
class StereoNoise:
    """Parameters of the active-stereo sensor model (lengths in metres, disparities in px).

    The right imager sits ``baseline_m`` to the camera's +x. Disparity d = fx * b / z gets
    Gaussian noise of ``disparity_sigma_px`` plus a smooth field of ``speckle_sigma_px``
    (patches of ``speckle_cell_px``), is rounded to ``disparity_step_px``, and
    ``speckle_island_fraction`` of the pixels lie in small islands shifted by up to
    ``speckle_island_px``. Pixels within ``edge_hole_px`` of a depth step of more than
    ``edge_threshold_m`` vanish with ``edge_hole_prob``; pixels the right imager cannot see
    (:func:`ir_shadow`) vanish always. Returns vanish at grazing angles as in
    :class:`DepthNoise`, and each pixel with ``pixel_dropout_prob``; depth outside
    [``min_range_m``, ``max_range_m``] is not returned; depth is stored in ``depth_unit_m``.
    """

    baseline_m: float = 0.05
    disparity_sigma_px: float = 0.08
    disparity_step_px: float = 1.0 / 8.0
    speckle_sigma_px: float = 0.05
    speckle_cell_px: float = 4.0
    speckle_island_fraction: float = 0.004
    speckle_island_px: float = 1.5
    edge_threshold_m: float = 0.02
    edge_hole_px: int = 2
    edge_hole_prob: float = 0.7
    shadow: bool = True
    grazing_start_deg: float = 70.0
    grazing_full_deg: float = 84.0
    pixel_dropout_prob: float = 0.003
    depth_unit_m: float = 0.001
    min_range_m: float = 0.2
    max_range_m: float = 4.0

    def __post_init__(self) -> None:
        _check_sensor_fields(self, "StereoNoise")
        if self.baseline_m <= 0:
            raise InputError("must be > 0", key="StereoNoise.baseline_m")
        if self.speckle_cell_px < 1:
            raise InputError("must be >= 1", key="StereoNoise.speckle_cell_px")

    @classmethod
    def exact(cls) -> StereoNoise:
        """Every random effect off: only the IR shadow and the ranges remain."""
        return cls(
            disparity_sigma_px=0.0,
            disparity_step_px=0.0,
            speckle_sigma_px=0.0,
            speckle_island_fraction=0.0,
            edge_hole_prob=0.0,
            grazing_start_deg=90.0,
            grazing_full_deg=90.0,
            pixel_dropout_prob=0.0,
            depth_unit_m=0.0,
        )

    def to_dict(self) -> dict[str, float | str]:
        return {"model": "stereo"} | {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _smooth_field(shape: tuple[int, int], cell: float, rng: np.random.Generator) -> np.ndarray:
    """A zero-mean, unit-variance-ish random field varying over ``cell`` pixels (bilinear)."""
    h, w = shape
    gh, gw = int(h / cell) + 2, int(w / cell) + 2
    coarse = rng.standard_normal((gh, gw))
    ys = np.arange(h) / cell
    xs = np.arange(w) / cell
    y0 = ys.astype(int)
    x0 = xs.astype(int)
    fy = (ys - y0)[:, None]
    fx = (xs - x0)[None, :]
    top = coarse[y0][:, x0] * (1 - fx) + coarse[y0][:, x0 + 1] * fx
    bottom = coarse[y0 + 1][:, x0] * (1 - fx) + coarse[y0 + 1][:, x0 + 1] * fx
    # bilinear blending lowers the variance; 1.5 brings it back near 1
    return 1.5 * (top * (1 - fy) + bottom * fy)


def ir_shadow(depth_m: np.ndarray, fx: float, baseline_m: float, tol_px: float = 0.5) -> np.ndarray:
    """Pixels (H,W) of a depth image [m, 0 = none] that the right imager cannot see.

    The right imager, ``baseline_m`` to the camera's +x, sees a point of column u at
    u - d(u), d = fx * b / z. A pixel is hidden when a pixel to its right lands at or left
    of it there (by more than ``tol_px``) and is nearer: the background beside the left
    side of a near object, in a band about as wide as the disparity difference.
    """
    z = np.asarray(depth_m, dtype=np.float64)
    h, w = z.shape
    with np.errstate(divide="ignore"):
        disparity = np.where(z > 0, fx * baseline_m / np.where(z > 0, z, 1.0), 0.0)
    x_right = np.arange(w, dtype=np.float64)[None, :] - disparity
    # the smallest right-image column of every pixel strictly to the right
    rev_min = np.minimum.accumulate(x_right[:, ::-1], axis=1)[:, ::-1]
    beyond = np.full((h, w), np.inf)
    beyond[:, :-1] = rev_min[:, 1:]
    return (z > 0) & (beyond < x_right - tol_px)


def _near_edges(clean: np.ndarray, threshold_m: float, radius_px: int) -> np.ndarray:
    """Pixels within ``radius_px`` of a 4-neighbour depth step over ``threshold_m`` (or of
    a pixel with no return beside a hit)."""
    h, w = clean.shape
    hit = clean > 0
    step = np.zeros((h, w), dtype=bool)
    dz_x = np.abs(np.diff(clean, axis=1))
    jump_x = (dz_x > threshold_m) | (hit[:, 1:] != hit[:, :-1])
    step[:, 1:] |= jump_x
    step[:, :-1] |= jump_x
    dz_y = np.abs(np.diff(clean, axis=0))
    jump_y = (dz_y > threshold_m) | (hit[1:, :] != hit[:-1, :])
    step[1:, :] |= jump_y
    step[:-1, :] |= jump_y
    near = step.copy()
    for _ in range(max(0, radius_px - 1)):
        grown = near.copy()
        grown[:, 1:] |= near[:, :-1]
        grown[:, :-1] |= near[:, 1:]
        grown[1:, :] |= near[:-1, :]
        grown[:-1, :] |= near[1:, :]
        near = grown
    return near & hit


def apply_stereo_noise(
    depth_clean_m: np.ndarray,
    incidence_cos: np.ndarray,
    fx: float,
    noise: StereoNoise,
    rng: np.random.Generator,
) -> NoisyDepth:
    """Active-stereo depth from a clean depth image (H,W) [m, 0 = no hit].

    ``incidence_cos`` (H,W) is |cos| of the angle between each ray and the surface normal;
    ``fx`` the focal length [px]. The ``flying`` mask is all False: a stereo matcher leaves
    holes at depth edges rather than mixed depths.
    """
    clean = np.asarray(depth_clean_m, dtype=np.float64)
    hit = clean > 0
    fb = fx * noise.baseline_m
    disparity = np.where(hit, fb / np.where(hit, clean, 1.0), 0.0)
    shape = clean.shape
    if noise.disparity_sigma_px > 0:
        disparity = disparity + rng.standard_normal(shape) * noise.disparity_sigma_px
    if noise.speckle_sigma_px > 0:
        disparity = disparity + _smooth_field(shape, noise.speckle_cell_px, rng) * (
            noise.speckle_sigma_px
        )
    if noise.speckle_island_fraction > 0:
        islands = _smooth_field(shape, 2.0, rng)
        threshold = np.quantile(islands, 1.0 - noise.speckle_island_fraction)
        shift = rng.uniform(-noise.speckle_island_px, noise.speckle_island_px)
        disparity = np.where(islands > threshold, disparity + shift, disparity)
    if noise.disparity_step_px > 0:
        disparity = np.round(disparity / noise.disparity_step_px) * noise.disparity_step_px
    keep = hit & (disparity > 0)
    z = np.where(keep, fb / np.where(keep, disparity, 1.0), 0.0)
    if noise.depth_unit_m > 0:
        z = np.round(z / noise.depth_unit_m) * noise.depth_unit_m
    if noise.shadow:
        keep &= ~ir_shadow(clean, fx, noise.baseline_m)
    if noise.edge_hole_prob > 0 and noise.edge_hole_px > 0:
        near = _near_edges(clean, noise.edge_threshold_m, int(noise.edge_hole_px))
        keep &= ~(near & (rng.random(shape) < noise.edge_hole_prob))
    if noise.grazing_start_deg < 90.0:
        angle = np.degrees(np.arccos(np.clip(incidence_cos, 0.0, 1.0)))
        span = max(noise.grazing_full_deg - noise.grazing_start_deg, 1e-9)
        p_drop = np.clip((angle - noise.grazing_start_deg) / span, 0.0, 1.0)
        keep &= rng.random(shape) >= p_drop
    if noise.pixel_dropout_prob > 0:
        keep &= rng.random(shape) >= noise.pixel_dropout_prob
    keep &= (z >= noise.min_range_m) & (z <= noise.max_range_m)
    depth = np.where(keep, z, 0.0).astype(np.float32)
    return NoisyDepth(depth_m=depth, flying=np.zeros(shape, dtype=bool))
