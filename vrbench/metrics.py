"""Image-quality metrics: how far a rendered image is from the reference image.

Conventions
    Renderers return linear, premultiplied RGBA (:mod:`vrbench.renderer`). Before any colour
    metric, both images are composited over the scenario's opaque background colour
    (:func:`composite_over`). RMSE, PSNR, SSIM and the Williams-Uselton split are computed on
    these *linear* RGB images; FLIP, a perceptual metric made for display images, is computed on
    the sRGB-encoded images (:func:`linear_to_srgb`, clipped to [0, 1]). Alpha is compared on
    its own (``rmse_alpha``).
Data range
    Every metric that needs one takes an explicit ``data_range`` (the distance between the
    smallest and largest possible value, 1.0 for images in [0, 1]); it is never guessed from the
    data, and :func:`compare_images` records it in its result.
Identical images
    ``rmse == 0``, ``psnr == inf`` (the MSE is zero: the ratio is unbounded; ``inf`` is a valid
    float in every results table and sorts as "best"), ``ssim == 1``, ``flip == 0``.
Williams-Uselton split
    Williams and Uselton (1999) classify image differences as *bias*, *structure* and *noise*.
    With ``d = test - reference`` (composited, linear RGB): ``bias`` is the signed mean of ``d``
    over all pixels and channels; ``r = d - bias``; ``structure`` is the RMS of the Gaussian
    low-pass of ``r`` (standard deviation :data:`STRUCTURE_SIGMA_PX` pixels, per channel, mirror
    boundaries) and ``noise`` is the RMS of the high-pass rest ``r - lowpass(r)``. A colour cast
    (different offsets per channel) is a spatially smooth error and counts as structure.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Sequence

import numpy as np

#: Standard deviation, in pixels, of the Gaussian low-pass that separates structure from noise.
#: Two pixels: pixel-to-pixel jitter (sampling noise, dithering) falls in the high-pass, while
#: errors that extend over several pixels (misplaced edges, banding, blur) fall in the low-pass.
STRUCTURE_SIGMA_PX = 2.0

#: SSIM window side (scikit-image's default): 7x7 pixels, uniform weights.
SSIM_WINDOW = 7

#: FLIP's default viewing condition: 67 pixels per degree of visual angle (a 0.7 m wide 4K
#: monitor seen from 0.7 m), as in the FLIP paper and package.
FLIP_PIXELS_PER_DEGREE = 67.0


def _as_float_image(image, name: str, channels: int | None = None) -> np.ndarray:
    a = np.asarray(image, dtype=np.float64)
    if a.ndim != 3 or (channels is not None and a.shape[-1] != channels):
        want = f"(height, width, {channels})" if channels else "(height, width, channels)"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} is empty: shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or Inf values; renderers must output finite "
                         "pixels")
    return a


def _same_shape(test: np.ndarray, reference: np.ndarray) -> None:
    if test.shape != reference.shape:
        raise ValueError(f"test and reference images differ in shape: {test.shape} vs "
                         f"{reference.shape}; render both at the same width and height")


def _check_range(data_range: float) -> float:
    r = float(data_range)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"data_range must be a positive finite number, got {data_range!r}")
    return r


def composite_over(rgba, background: Sequence[float]) -> np.ndarray:
    """Composite a premultiplied RGBA image over an opaque background colour.

    ``rgb_out = rgb + (1 - alpha) * background``, in linear space.

    Parameters
    ----------
    rgba : array_like
        ``(height, width, 4)`` linear, premultiplied RGBA.
    background : sequence of float
        Linear RGB background colour, three values.

    Returns
    -------
    ndarray
        ``(height, width, 3)`` float64 linear RGB.
    """
    a = _as_float_image(rgba, "rgba", channels=4)
    bg = np.asarray(background, dtype=np.float64).reshape(-1)
    if bg.shape != (3,) or not np.all(np.isfinite(bg)):
        raise ValueError(f"background must be three finite linear RGB values, got {background!r}")
    return a[..., :3] + (1.0 - a[..., 3:4]) * bg


def linear_to_srgb(linear) -> np.ndarray:
    """Encode linear RGB with the sRGB transfer function (IEC 61966-2-1), clipped to [0, 1].

    Values are clipped to [0, 1] first: the result is a display (LDR) image, as PNG files and
    LDR-FLIP expect. ``s = 12.92 x`` for ``x <= 0.0031308``, else ``1.055 x^(1/2.4) - 0.055``.

    Parameters
    ----------
    linear : array_like
        Linear values, any shape.

    Returns
    -------
    ndarray
        sRGB-encoded float64 values in [0, 1], same shape.
    """
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def root_mean_square_error(test, reference) -> float:
    """Root mean square difference over all pixels and channels.

    Parameters
    ----------
    test, reference : array_like
        Images of the same shape ``(height, width, channels)``.

    Returns
    -------
    float
        ``sqrt(mean((test - reference)^2))``, 0 for identical images.
    """
    t = _as_float_image(test, "test")
    r = _as_float_image(reference, "reference")
    _same_shape(t, r)
    return float(np.sqrt(np.mean((t - r) ** 2)))


def peak_signal_noise_ratio(test, reference, *, data_range: float) -> float:
    """Peak signal-to-noise ratio in decibels.

    ``PSNR = 10 log10(data_range^2 / MSE)``.

    Parameters
    ----------
    test, reference : array_like
        Images of the same shape ``(height, width, channels)``.
    data_range : float
        Distance between the smallest and largest possible pixel value (1.0 for [0, 1]).

    Returns
    -------
    float
        PSNR in dB; ``inf`` when the images are identical (MSE = 0).
    """
    rng = _check_range(data_range)
    t = _as_float_image(test, "test")
    r = _as_float_image(reference, "reference")
    _same_shape(t, r)
    mse = float(np.mean((t - r) ** 2))
    if mse == 0.0:
        return math.inf
    return float(10.0 * np.log10(rng * rng / mse))


def structural_similarity(test, reference, *, data_range: float) -> float:
    """Mean structural similarity (SSIM, Wang et al. 2004) of two colour images.

    scikit-image's implementation with ``channel_axis=-1`` and an explicit ``data_range``,
    uniform 7x7 windows (:data:`SSIM_WINDOW`). Images smaller than the window: the window shrinks
    to the largest odd size that fits (``min(height, width)`` or one less); images with a side
    shorter than 3 pixels have no 3x3 neighbourhood and SSIM is undefined: ``nan`` is returned.

    Parameters
    ----------
    test, reference : array_like
        Images of the same shape ``(height, width, channels)``.
    data_range : float
        Distance between the smallest and largest possible pixel value (1.0 for [0, 1]).

    Returns
    -------
    float
        Mean SSIM in [-1, 1]; 1 for identical images; ``nan`` for images under 3 pixels a side.
    """
    from skimage.metrics import structural_similarity as _ssim

    rng = _check_range(data_range)
    t = _as_float_image(test, "test")
    r = _as_float_image(reference, "reference")
    _same_shape(t, r)
    side = min(t.shape[0], t.shape[1])
    if side < 3:
        return math.nan
    win = min(SSIM_WINDOW, side if side % 2 == 1 else side - 1)
    return float(_ssim(t, r, data_range=rng, channel_axis=-1, win_size=win))


def _call_flip(reference: np.ndarray, test: np.ndarray, dynamic_range: str,
               parameters: dict) -> float:
    """Call ``flip_evaluator.evaluate``, turning its ``sys.exit`` and errors into ValueError."""
    import flip_evaluator

    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured):
            _, mean, _ = flip_evaluator.evaluate(reference, test, dynamic_range,
                                                 applyMagma=False, computeMeanError=True,
                                                 parameters=parameters)
    except SystemExit as exc:  # the package exits the interpreter on bad arguments
        message = captured.getvalue().replace("Exiting.", "").strip() or f"exit code {exc.code}"
        raise ValueError(f"flip_evaluator rejected its arguments: {message}") from None
    except RuntimeError as exc:  # e.g. "Reference and test image resolutions differ."
        raise ValueError(f"flip_evaluator failed: {exc}") from exc
    return float(mean)


def flip_error(test_srgb, reference_srgb, *,
               pixels_per_degree: float = FLIP_PIXELS_PER_DEGREE) -> float:
    """Mean LDR-FLIP error (Andersson et al. 2020) of two sRGB display images.

    Uses the ``flip-evaluator`` package in 'LDR' mode, which expects sRGB-encoded values in
    [0, 1] (use :func:`linear_to_srgb`). Bad arguments raise ValueError; the package's own
    ``sys.exit`` on bad arguments is caught and turned into ValueError too.

    Parameters
    ----------
    test_srgb, reference_srgb : array_like
        ``(height, width, 3)`` sRGB images with values in [0, 1].
    pixels_per_degree : float, optional
        Assumed viewing condition, in pixels per degree of visual angle (default 67).

    Returns
    -------
    float
        Mean FLIP error in [0, 1]; 0 for identical images.
    """
    t = _as_float_image(test_srgb, "test_srgb", channels=3)
    r = _as_float_image(reference_srgb, "reference_srgb", channels=3)
    _same_shape(t, r)
    for name, a in (("test_srgb", t), ("reference_srgb", r)):
        if a.min() < 0.0 or a.max() > 1.0:
            raise ValueError(f"{name} must be sRGB values in [0, 1] for LDR-FLIP, got range "
                             f"[{a.min():.4g}, {a.max():.4g}]; encode with linear_to_srgb()")
    return _call_flip(np.ascontiguousarray(r, dtype=np.float32),
                      np.ascontiguousarray(t, dtype=np.float32),
                      "LDR", {"ppd": float(pixels_per_degree)})


def error_components(test, reference, *, sigma_px: float = STRUCTURE_SIGMA_PX) -> dict:
    """Split the difference of two images into bias, structure and noise (Williams-Uselton).

    With ``d = test - reference``: ``bias = mean(d)`` (signed, over all pixels and channels);
    ``r = d - bias``; ``low = G_sigma * r`` (Gaussian low-pass over the two image axes, each
    channel on its own, mirror boundaries); ``structure = rms(low)``; ``noise = rms(r - low)``.
    A constant offset is pure bias; uncorrelated per-pixel errors are mostly noise (a white-noise
    error keeps only about ``1 / (2 sigma sqrt(pi))`` of its RMS in the low-pass); errors smooth
    over many pixels are structure.

    Parameters
    ----------
    test, reference : array_like
        Images of the same shape ``(height, width, channels)``, normally composited linear RGB.
    sigma_px : float, optional
        Standard deviation of the low-pass, in pixels (default :data:`STRUCTURE_SIGMA_PX`).

    Returns
    -------
    dict
        ``{"bias": float, "structure": float, "noise": float}``.
    """
    from scipy.ndimage import gaussian_filter

    if not (math.isfinite(sigma_px) and sigma_px > 0):
        raise ValueError(f"sigma_px must be a positive number of pixels, got {sigma_px!r}")
    t = _as_float_image(test, "test")
    r = _as_float_image(reference, "reference")
    _same_shape(t, r)
    d = t - r
    bias = float(np.mean(d))
    resid = d - bias
    low = gaussian_filter(resid, sigma=(sigma_px, sigma_px, 0.0), mode="mirror")
    return {
        "bias": bias,
        "structure": float(np.sqrt(np.mean(low ** 2))),
        "noise": float(np.sqrt(np.mean((resid - low) ** 2))),
    }


COLOR_SPACE = "linear (rmse/psnr/ssim/bias/structure/noise), sRGB (flip)"


def compare_images(test_rgba, reference_rgba, *, background: Sequence[float],
                   data_range: float = 1.0) -> dict:
    """Every quality metric of a rendered image against its reference.

    Both images are composited over ``background`` first; RMSE, PSNR, SSIM and the
    Williams-Uselton split are computed on linear RGB, FLIP on the sRGB encoding (clipped to
    [0, 1]), and ``rmse_alpha`` on the alpha channels.

    Parameters
    ----------
    test_rgba, reference_rgba : array_like
        ``(height, width, 4)`` linear premultiplied RGBA images of the same size.
    background : sequence of float
        The scenario's linear RGB background colour.
    data_range : float, optional
        Data range of the linear images for PSNR and SSIM (default 1.0).

    Returns
    -------
    dict
        Keys ``rmse, psnr, ssim, flip, bias, structure, noise, rmse_alpha`` (floats),
        ``data_range`` (float) and ``color_space`` (str, which space each metric used).
    """
    rng = _check_range(data_range)
    t4 = _as_float_image(test_rgba, "test_rgba", channels=4)
    r4 = _as_float_image(reference_rgba, "reference_rgba", channels=4)
    _same_shape(t4, r4)
    t = composite_over(t4, background)
    r = composite_over(r4, background)
    result = {
        "rmse": root_mean_square_error(t, r),
        "psnr": peak_signal_noise_ratio(t, r, data_range=rng),
        "ssim": structural_similarity(t, r, data_range=rng),
        "flip": flip_error(linear_to_srgb(t), linear_to_srgb(r)),
    }
    result.update(error_components(t, r))
    result["rmse_alpha"] = root_mean_square_error(t4[..., 3:4], r4[..., 3:4])
    result["data_range"] = rng
    result["color_space"] = COLOR_SPACE
    return result
