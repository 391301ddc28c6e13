"""Tests of vrbench.metrics against cases whose answer can be worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vrbench import metrics
from vrbench.metrics import (
    STRUCTURE_SIGMA_PX,
    compare_images,
    composite_over,
    error_components,
    flip_error,
    linear_to_srgb,
    peak_signal_noise_ratio,
    root_mean_square_error,
    structural_similarity,
)


def _smooth_image(h=48, w=64, seed=0):
    """A smooth colourful RGB image in about [0.1, 0.9]."""
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, np.pi, 3)
    return np.stack([0.5 + 0.4 * np.sin(4 * x + 3 * y + p) for p in phase], axis=-1)


def _rgba(rgb, alpha):
    """Premultiplied RGBA from straight colour and an alpha image."""
    a = np.asarray(alpha, dtype=np.float64)[..., None]
    return np.concatenate([rgb * a, a], axis=-1)


# -- compositing and sRGB ---------------------------------------------------------------------
def test_composite_over_transparent_opaque_and_half():
    rgba = np.zeros((1, 3, 4))
    rgba[0, 1] = [0.2, 0.4, 0.6, 1.0]  # opaque
    rgba[0, 2] = [0.1, 0.0, 0.3, 0.5]  # half transparent, premultiplied
    out = composite_over(rgba, (0.5, 0.25, 1.0))
    np.testing.assert_allclose(out[0, 0], [0.5, 0.25, 1.0])  # background shows through
    np.testing.assert_allclose(out[0, 1], [0.2, 0.4, 0.6])  # background hidden
    np.testing.assert_allclose(out[0, 2], [0.1 + 0.25, 0.0 + 0.125, 0.3 + 0.5])
    assert out.shape == (1, 3, 3)


def test_composite_over_rejects_bad_background_and_shape():
    with pytest.raises(ValueError, match="background"):
        composite_over(np.zeros((2, 2, 4)), (0.0, 0.0))
    with pytest.raises(ValueError, match="shape"):
        composite_over(np.zeros((2, 2, 3)), (0.0, 0.0, 0.0))


def test_linear_to_srgb_known_values():
    out = linear_to_srgb([0.0, 0.001, 0.0031308, 0.5, 1.0, 2.0, -1.0])
    np.testing.assert_allclose(out[:2], [0.0, 0.01292])
    np.testing.assert_allclose(out[2], 12.92 * 0.0031308, rtol=1e-6)
    np.testing.assert_allclose(out[3], 1.055 * 0.5 ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(out[4:], [1.0, 1.0, 0.0])  # clipped to the display range
    assert np.all(np.diff(linear_to_srgb(np.linspace(0, 1, 100))) > 0)


# -- RMSE / PSNR ----------------------------------------------------------------------------
def test_psnr_of_a_known_mse():
    ref = _smooth_image()
    offset = 0.05
    test = ref + offset  # MSE = offset^2 exactly
    assert root_mean_square_error(test, ref) == pytest.approx(offset)
    assert peak_signal_noise_ratio(test, ref, data_range=1.0) == pytest.approx(
        10 * math.log10(1.0 / offset**2))
    # a data range twice as large adds 20 log10(2) dB
    assert peak_signal_noise_ratio(test, ref, data_range=2.0) == pytest.approx(
        10 * math.log10(1.0 / offset**2) + 20 * math.log10(2.0))


def test_identical_images_give_zero_rmse_and_infinite_psnr():
    ref = _smooth_image()
    assert root_mean_square_error(ref, ref) == 0.0
    assert peak_signal_noise_ratio(ref, ref, data_range=1.0) == math.inf


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_data_range_must_be_positive(bad):
    ref = _smooth_image()
    with pytest.raises(ValueError, match="data_range"):
        peak_signal_noise_ratio(ref, ref, data_range=bad)


def test_shape_mismatch_and_nan_are_rejected():
    ref = _smooth_image()
    with pytest.raises(ValueError, match="differ in shape"):
        root_mean_square_error(ref[:-1], ref)
    bad = ref.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        root_mean_square_error(bad, ref)


# -- SSIM and FLIP ----------------------------------------------------------------------------
def test_ssim_and_flip_are_perfect_for_identical_images_and_worsen_with_noise():
    ref = _smooth_image()
    rng = np.random.default_rng(1)
    noise = rng.normal(size=ref.shape)
    ssim, flip = [], []
    for sigma in (0.0, 0.02, 0.08, 0.2):
        test = np.clip(ref + sigma * noise, 0, 1)
        ssim.append(structural_similarity(test, ref, data_range=1.0))
        flip.append(flip_error(linear_to_srgb(test), linear_to_srgb(ref)))
    assert ssim[0] == pytest.approx(1.0)
    assert flip[0] == 0.0
    assert all(a > b for a, b in zip(ssim, ssim[1:], strict=False)), ssim
    assert all(a < b for a, b in zip(flip, flip[1:], strict=False)), flip


def test_ssim_window_shrinks_for_small_images_and_is_nan_below_three_pixels():
    rng = np.random.default_rng(2)
    small = rng.uniform(size=(4, 5, 3))  # window 3 (largest odd <= 4)
    assert structural_similarity(small, small, data_range=1.0) == pytest.approx(1.0)
    assert structural_similarity(small, 1 - small, data_range=1.0) < 0.5
    assert math.isnan(structural_similarity(small[:2], small[:2], data_range=1.0))


def test_flip_rejects_values_outside_the_ldr_range():
    ref = _smooth_image()
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        flip_error(ref * 2.0, ref)


def test_flip_sys_exit_becomes_value_error():
    ref = linear_to_srgb(_smooth_image())
    # a negative pixels-per-degree makes flip_evaluator call sys.exit(1)
    with pytest.raises(ValueError, match="pixels per degree must be positive"):
        flip_error(ref, ref, pixels_per_degree=-1.0)
    with pytest.raises(ValueError, match="rejected"):
        metrics._call_flip(ref.astype(np.float32), ref.astype(np.float32), "XDR", {})


# -- Williams-Uselton split -------------------------------------------------------------------
def test_constant_offset_is_pure_bias():
    ref = _smooth_image()
    parts = error_components(ref - 0.03, ref)
    assert parts["bias"] == pytest.approx(-0.03)
    assert parts["structure"] < 1e-12
    assert parts["noise"] < 1e-12


def test_white_noise_error_is_noise_not_structure():
    ref = _smooth_image(96, 96)
    rng = np.random.default_rng(3)
    sigma = 0.05
    parts = error_components(ref + rng.normal(scale=sigma, size=ref.shape), ref)
    assert abs(parts["bias"]) < 0.1 * sigma
    assert parts["noise"] > 5 * parts["structure"]
    # the low-pass keeps about 1 / (2 sigma_px sqrt(pi)) of white noise's RMS
    expected = sigma / (2 * STRUCTURE_SIGMA_PX * math.sqrt(math.pi))
    assert parts["structure"] == pytest.approx(expected, rel=0.3)
    assert parts["noise"] == pytest.approx(sigma, rel=0.1)


def test_smooth_ramp_error_is_structure_not_noise():
    ref = _smooth_image(64, 64)
    ramp = np.linspace(-0.05, 0.05, 64)[None, :, None] * np.ones_like(ref)
    parts = error_components(ref + ramp, ref)
    assert abs(parts["bias"]) < 1e-12  # the ramp has zero mean
    assert parts["structure"] > 10 * parts["noise"]
    assert parts["structure"] == pytest.approx(np.sqrt(np.mean(ramp**2)), rel=0.05)


# -- compare_images -------------------------------------------------------------------------
def test_compare_images_identical():
    rgb = _smooth_image()
    rgba = _rgba(rgb, np.linspace(0, 1, rgb.shape[1])[None, :] * np.ones(rgb.shape[:2]))
    out = compare_images(rgba, rgba, background=(0.1, 0.2, 0.3))
    assert out["rmse"] == 0.0 and out["psnr"] == math.inf
    assert out["ssim"] == pytest.approx(1.0) and out["flip"] == 0.0
    assert out["bias"] == 0.0 and out["structure"] == 0.0 and out["noise"] == 0.0
    assert out["rmse_alpha"] == 0.0 and out["data_range"] == 1.0
    assert "linear" in out["color_space"] and "sRGB" in out["color_space"]


def test_compare_images_composites_over_the_background_first():
    rgb = _smooth_image()
    empty = np.zeros(rgb.shape[:2] + (4,))
    # A transparent image against an opaque black one: over a black background they agree
    # in colour (alpha still differs); over white they differ by 1 everywhere.
    black = _rgba(np.zeros_like(rgb), np.ones(rgb.shape[:2]))
    on_black = compare_images(empty, black, background=(0, 0, 0))
    on_white = compare_images(empty, black, background=(1, 1, 1))
    assert on_black["rmse"] == 0.0 and on_black["rmse_alpha"] == pytest.approx(1.0)
    assert on_white["rmse"] == pytest.approx(1.0) and on_white["bias"] == pytest.approx(1.0)
    assert on_white["flip"] > 0.5


def test_compare_images_metrics_agree_with_the_functions():
    rgb = _smooth_image()
    rng = np.random.default_rng(4)
    ref = _rgba(rgb, np.full(rgb.shape[:2], 0.8))
    test = ref + rng.normal(scale=0.01, size=ref.shape)
    bg = (0.2, 0.2, 0.2)
    out = compare_images(test, ref, background=bg, data_range=1.0)
    t, r = composite_over(test, bg), composite_over(ref, bg)
    assert out["rmse"] == pytest.approx(root_mean_square_error(t, r))
    assert out["psnr"] == pytest.approx(10 * math.log10(1 / out["rmse"] ** 2))
    assert out["ssim"] == pytest.approx(structural_similarity(t, r, data_range=1.0))
    assert out["rmse_alpha"] == pytest.approx(np.sqrt(np.mean((test - ref)[..., 3] ** 2)))
    total = out["bias"] ** 2 + out["structure"] ** 2 + out["noise"] ** 2
    assert total == pytest.approx(out["rmse"] ** 2, rel=0.05)  # the parts add up in energy
