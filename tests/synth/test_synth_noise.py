"""The depth noise model on synthetic depth images."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.synth.noise import (
    DepthNoise,
    StereoNoise,
    apply_depth_noise,
    apply_stereo_noise,
    ir_shadow,
)

OFF = DepthNoise.none()


def _flat(z: float, shape=(120, 160)) -> np.ndarray:
    return np.full(shape, z, dtype=np.float32)


def test_sigma_grows_with_depth_squared():
    noise = DepthNoise(**{**OFF.to_dict(), "sigma_base_m": 0.0, "sigma_quadratic_per_m": 0.002})
    rng = np.random.default_rng(0)
    std = {}
    for z in (0.5, 1.5):
        out = apply_depth_noise(_flat(z), np.ones((120, 160)), 600.0, noise, rng).depth_m
        std[z] = float(np.std(out - z))
    assert std[0.5] == pytest.approx(0.002 * 0.25, rel=0.05)
    assert std[1.5] / std[0.5] == pytest.approx(9.0, rel=0.08)


def test_disparity_and_unit_quantisation():
    noise = DepthNoise(
        **{**OFF.to_dict(), "disparity_step_px": 0.25, "baseline_m": 0.05, "depth_unit_m": 0.001}
    )
    z = np.linspace(0.9, 1.1, 160, dtype=np.float32)[None].repeat(4, axis=0)
    out = apply_depth_noise(z, np.ones(z.shape), 600.0, noise, np.random.default_rng(1)).depth_m
    levels = np.unique(np.round(out, 6))
    # Depth levels are dz = z^2 * step / (f * b) apart (8.3 mm at 1 m), not 1 mm.
    gaps = np.diff(levels)
    expect = ((levels[:-1] + levels[1:]) / 2) ** 2 * 0.25 / (600.0 * 0.05)
    assert np.all(np.abs(gaps - expect) <= 0.0011)
    assert np.allclose(np.round(out / 0.001) * 0.001, out, atol=1e-6)
    assert np.abs(out - z).max() <= 0.5 * expect.max() + 0.0006


def test_grazing_and_dropout_remove_returns():
    noise = DepthNoise(**{**OFF.to_dict(), "grazing_start_deg": 70.0, "grazing_full_deg": 80.0})
    cos = np.full((120, 160), np.cos(np.radians(85.0)))
    cos[:, :80] = 1.0
    out = apply_depth_noise(_flat(1.0), cos, 600.0, noise, np.random.default_rng(2)).depth_m
    assert np.all(out[:, :80] > 0) and np.all(out[:, 80:] == 0)
    noise = DepthNoise(**{**OFF.to_dict(), "blob_dropout_fraction": 0.05})
    out = apply_depth_noise(_flat(1.0), np.ones((120, 160)), 600.0, noise, np.random.default_rng(3))
    assert np.mean(out.depth_m == 0) == pytest.approx(0.05, abs=0.01)


def test_flying_pixels_mix_depths_at_edges_only():
    z = _flat(2.0)
    z[:, :80] = 1.0
    noise = DepthNoise(**{**OFF.to_dict(), "flying_pixel_prob": 1.0, "edge_threshold_m": 0.05})
    out = apply_depth_noise(z, np.ones(z.shape), 600.0, noise, np.random.default_rng(4))
    assert out.flying[:, 79:81].all()
    assert not out.flying[:, :79].any() and not out.flying[:, 81:].any()
    mixed = out.depth_m[:, 79:81]
    assert np.all((mixed > 1.0) & (mixed < 2.0))


def test_no_noise_is_exact_and_bad_parameters_are_refused():
    z = np.random.default_rng(5).uniform(0.3, 2.0, (60, 80)).astype(np.float32)
    out = apply_depth_noise(z, np.ones(z.shape), 600.0, OFF, np.random.default_rng(6))
    assert np.array_equal(out.depth_m, z)
    with pytest.raises(InputError, match="sigma_base_m"):
        DepthNoise(sigma_base_m=-0.001)
    with pytest.raises(InputError, match="max_range_m"):
        DepthNoise(min_range_m=2.0, max_range_m=1.0)


# ----- the active-stereo sensor ---------------------------------------------------------

EXACT = StereoNoise.exact()


def _stereo(**kw) -> StereoNoise:
    return StereoNoise(**{**{k: v for k, v in EXACT.to_dict().items() if k != "model"}, **kw})


def test_stereo_quantisation_error_grows_with_depth_squared():
    noise = _stereo(disparity_step_px=0.25, shadow=False)
    err = {}
    for z0 in (0.5, 2.0):
        z = np.linspace(z0 * 0.97, z0 * 1.03, 160, dtype=np.float32)[None].repeat(8, axis=0)
        out = apply_stereo_noise(z, np.ones(z.shape), 600.0, noise, np.random.default_rng(0))
        assert np.all(out.depth_m > 0)
        err[z0] = float(np.abs(out.depth_m - z).max())
        # half a disparity step: dz = z^2 * step / (2 f b)
        assert err[z0] <= (z0 * 1.03) ** 2 * 0.25 / (2 * 600.0 * 0.05) * 1.01
    assert err[2.0] / err[0.5] == pytest.approx(16.0, rel=0.15)


def test_stereo_disparity_noise_is_quadratic_and_speckle_is_correlated():
    white = _stereo(disparity_sigma_px=0.1, shadow=False)
    std = {}
    for z in (0.5, 1.5):
        out = apply_stereo_noise(
            _flat(z), np.ones((120, 160)), 600.0, white, np.random.default_rng(1)
        )
        std[z] = float(np.std(out.depth_m - z))
    assert std[1.5] / std[0.5] == pytest.approx(9.0, rel=0.1)
    speckle = _stereo(speckle_sigma_px=0.2, speckle_cell_px=6.0, shadow=False)
    err = apply_stereo_noise(
        _flat(1.0), np.ones((120, 160)), 600.0, speckle, np.random.default_rng(2)
    )
    e = err.depth_m - 1.0
    neighbour = np.corrcoef(e[:, :-1].ravel(), e[:, 1:].ravel())[0, 1]
    assert neighbour > 0.8 and float(np.std(e)) > 0.001


def test_stereo_holes_along_depth_edges():
    z = _flat(2.0)
    z[:, :80] = 1.0  # near on the left: its right edge casts no IR shadow
    noise = _stereo(edge_hole_prob=1.0, edge_hole_px=2, shadow=False)
    out = apply_stereo_noise(z, np.ones(z.shape), 600.0, noise, np.random.default_rng(3)).depth_m
    assert np.all(out[5:-5, 78:82] == 0), "the two pixels either side of the step"
    assert np.all(out[5:-5, :77] > 0) and np.all(out[5:-5, 83:] > 0)
    assert np.all(out[5:-5, 5:75] == pytest.approx(1.0))


def test_ir_shadow_lies_left_of_a_near_object():
    z = _flat(2.0)
    z[:, 80:] = 1.0  # near on the right: the background left of it is hidden
    width = 600.0 * 0.05 * (1 / 1.0 - 1 / 2.0)  # 15 px: the disparity difference
    shadow = ir_shadow(z, 600.0, 0.05)
    cols = np.flatnonzero(shadow.all(axis=0))
    assert cols.min() == pytest.approx(80 - width, abs=1) and cols.max() == 79
    assert not shadow[:, :64].any() and not shadow[:, 80:].any()
    out = apply_stereo_noise(z, np.ones(z.shape), 600.0, _stereo(), np.random.default_rng(4))
    assert np.array_equal(out.depth_m == 0, shadow)
    assert not ir_shadow(z[:, ::-1].copy(), 600.0, 0.05).any(), "no shadow right of it"


def test_stereo_parameters_are_checked_and_recorded():
    with pytest.raises(InputError, match=r"StereoNoise\.baseline_m"):
        StereoNoise(baseline_m=0.0)
    with pytest.raises(InputError, match=r"StereoNoise\.disparity_sigma_px"):
        StereoNoise(disparity_sigma_px=-1.0)
    assert StereoNoise().to_dict()["model"] == "stereo"
    assert "model" not in DepthNoise().to_dict()
