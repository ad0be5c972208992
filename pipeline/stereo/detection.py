"""Sub-pixel detection of projected dots (thesis §2.6, replacing the circular Hough transform).

Two entry points, both pure functions on one image (``uint8`` or ``uint16``, shape (H, W)):

* :func:`refine_dots` measures dots in small windows around given pixel positions — used every frame
  while tracking (a run's dots move a pixel or two between frames at 100 fps);
* :func:`detect_dots` finds candidates in the whole frame (local-background threshold and connected
  components), then measures them with :func:`refine_dots`.

The measurement in each window: background = median of the window's border ring; centre by an
iterated Gaussian-weighted centroid with the weight's pull removed exactly for a Gaussian spot
(x0 = c + (x_w − c)(s² + s_w²)/s_w²), which reaches the noise limit (Cramér–Rao ≈ 0.8 σ_noise / peak px).
A window holding a saturated pixel, the image border, a spot of the wrong size (±20 % of the frame's
median, the thesis' radius rule), wrong flux or elongated shape is rejected, never centroided.
Pixel centres are integer coordinates, origin top-left; positions are (u, v) = (column, row).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.errors import DetectionError
from tankside.pipeline.types import Array, Image

#: Reason codes in ``DotMeasurements.reason`` (0 = accepted).
OK, BORDER, SATURATED, FAINT, SIZE, FLUX, SHAPE, DUPLICATE, MOVED, MISFIT = range(10)
REASONS = ("ok", "border", "saturated", "faint", "size", "flux", "shape", "duplicate", "moved", "misfit")


@dataclass(frozen=True)
class DetectorConfig:
    """Settings of the dot detector.

    Attributes:
        window: odd window size in px for each dot's measurement.
        weight_sigma_px: width of the Gaussian weight; None = the spot's own width (matched filter).
        min_snr: minimum peak above background in units of the noise σ.
        saturation: pixel value counted as saturated; None = the dtype's maximum − 1.
        size_tolerance: accepted spot-size deviation from the frame median (0.2 = ±20 %).
        flux_range: accepted flux as a fraction of the frame median (low, high).
        max_elongation: maximum 1 − λmin/λmax of the spot's covariance.
        iterations: centroid iterations.
        background_box_px: box size of the local background used to find candidates.
        max_candidate_area_px: connected components larger than this are not dots (glare, blobs).
        max_misfit: a window whose residual after fitting a Gaussian spot exceeds this many times the
            frame's median (and 3× pure noise), or whose background ring is this many times noisier
            than the frame's median, is rejected: a dot half under dust, or next to a speck.
        max_gradient: a window whose background still slopes after the fitted spot (opposite sides' mean
            difference) by more than this many times that difference's noise (σ √(2/window), σ the frame's
            median ring noise) is rejected as a misfit: a dot on the edge of a dust shadow, glare or a bubble's
            halo, whose centroid the slope pulls by up to a few tenths of a pixel (0 = off).
        max_sigma_px: largest spot σ the centroid iteration may settle on (px); raise it, with
            ``window`` (≈ 8 σ) and ``max_candidate_area_px``, for larger spots such as sticker markers.
    """

    window: int = 9
    weight_sigma_px: float | None = None
    min_snr: float = 8.0
    saturation: float | None = None
    size_tolerance: float = 0.2
    flux_range: tuple[float, float] = (0.4, 2.5)
    max_elongation: float = 0.35
    iterations: int = 2
    background_box_px: int = 31
    max_candidate_area_px: int = 120
    max_misfit: float = 1.7
    max_sigma_px: float = 3.0
    max_gradient: float = 4.0


@dataclass
class DotMeasurements:
    """Per-window results of :func:`refine_dots` (N windows).

    uv (N, 2) px; sigma (N,) spot σ px; flux (N,) DN·px²; peak_snr (N,); elongation (N,);
    reason (N,) int code, 0 = accepted (see ``REASONS``); ``ok`` = reason == 0.
    """

    uv: Array
    sigma: Array
    flux: Array
    peak_snr: Array
    elongation: Array
    reason: NDArray[np.int8]

    @property
    def ok(self) -> NDArray[np.bool_]:
        return np.asarray(self.reason == OK)

    def subset(self, keep: NDArray[np.bool_]) -> DotMeasurements:
        return DotMeasurements(
            self.uv[keep],
            self.sigma[keep],
            self.flux[keep],
            self.peak_snr[keep],
            self.elongation[keep],
            self.reason[keep],
        )


def _check_image(image: Image) -> None:
    if not isinstance(image, np.ndarray) or image.ndim != 2:
        shape = getattr(image, "shape", None)
        raise DetectionError(f"image must be a 2-D array (H, W), got shape {shape}")
    if image.dtype not in (np.uint8, np.uint16):
        raise DetectionError(f"image dtype {image.dtype} not supported; use uint8 or uint16")


def _saturation(image: Image, cfg: DetectorConfig) -> float:
    if cfg.saturation is not None:
        return cfg.saturation
    return float(np.iinfo(image.dtype).max) - 1.0


def refine_dots(
    image: Image,
    centers: Array,
    cfg: DetectorConfig = DetectorConfig(),
    consistency: bool = True,
    reference: tuple[float, float] | None = None,
) -> DotMeasurements:
    """Measure dots in windows centred on ``centers`` (N, 2) px.

    ``consistency`` applies the size/flux tests against the median of the accepted windows (or against
    ``reference`` = (median σ px, median flux) when given, e.g. the run's values while tracking).
    A window whose dot lies more than 0.75 px from its centre is measured again centred on the dot.
    """
    _check_image(image)
    c = np.ascontiguousarray(np.asarray(centers, dtype=np.float64).reshape(-1, 2))
    if len(c) == 0:
        return _empty()
    from tankside.pipeline.stereo.kernels import refine_windows

    prm, ref, cons = _detector_arrays(image, cfg, reference)
    uv, s, flux, snr, elong, reason, _, _, _ = refine_windows(
        np.ascontiguousarray(image), c, int(cfg.window), int(cfg.iterations), prm, consistency, ref, cons
    )
    return DotMeasurements(uv=uv, sigma=s, flux=flux, peak_snr=snr, elongation=elong, reason=reason)


def _empty() -> DotMeasurements:
    e = np.zeros(0)
    return DotMeasurements(np.zeros((0, 2)), e, e.copy(), e.copy(), e.copy(), np.zeros(0, dtype=np.int8))


def _detector_arrays(
    image: Image, cfg: DetectorConfig, reference: tuple[float, float] | None
) -> tuple[Array, Array, Array]:
    """The kernels' settings (see :func:`.kernels.refine_windows`): per-window prm, the reference (σ, flux) or
    NaNs, and the consistency tests' cons."""
    prm = np.array(
        [cfg.weight_sigma_px or 0.0, cfg.min_snr, _saturation(image, cfg), cfg.max_sigma_px, cfg.max_elongation],
        dtype=np.float64,
    )
    ref = np.array(reference if reference is not None else (np.nan, np.nan), dtype=np.float64)
    lo, hi = cfg.flux_range
    return prm, ref, np.array([cfg.max_misfit, cfg.size_tolerance, lo, hi, cfg.max_gradient], dtype=np.float64)


def _refine_numpy(
    image: Image,
    centers: Array,
    cfg: DetectorConfig = DetectorConfig(),
    consistency: bool = True,
    reference: tuple[float, float] | None = None,
) -> DotMeasurements:
    """Reference implementation of :func:`refine_dots` in vectorised numpy (tests compare the two)."""
    _check_image(image)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    if len(c) == 0:
        return _empty()
    m, noise, resid, grad = _measure_numpy(image, c, cfg)
    shift = np.abs(m.uv - np.rint(np.where(np.isfinite(c), c, 0))).max(axis=1)
    again = np.flatnonzero((shift > 0.75) & np.isin(m.reason, (OK, SHAPE)))
    if len(again):
        m2, noise2, resid2, grad2 = _measure_numpy(image, m.uv[again], cfg)
        for name in ("uv", "sigma", "flux", "peak_snr", "elongation", "reason"):
            getattr(m, name)[again] = getattr(m2, name)
        noise[again] = noise2
        resid[again] = resid2
        grad[again] = grad2
    if consistency:
        _consistency(m, noise, resid, grad, cfg, reference)
    return m


def _consistency(
    m: DotMeasurements,
    noise: NDArray[np.float32],
    resid: NDArray[np.float32],
    grad: NDArray[np.float32],
    cfg: DetectorConfig,
    reference: tuple[float, float] | None,
) -> None:
    """Reject windows inconsistent with the frame's dots: misfit (fit residual, ring noise, background gradient),
    size (±20 %) and flux (in place)."""
    reason, s, flux = m.reason, m.sigma, m.flux
    good = reason == OK
    if good.sum() >= 5:
        noise_ref = float(np.median(noise[good]))
        chi = resid / (cfg.window**2 * noise_ref**2)
        chi_ref = max(3.0, cfg.max_misfit * float(np.median(chi[good])))
        misfit = (chi > chi_ref) | (noise > cfg.max_misfit * noise_ref)
        if cfg.max_gradient > 0:  # side-mean difference in units of its noise (σ √(2 / W))
            misfit |= grad > cfg.max_gradient * noise_ref * np.sqrt(2.0 / cfg.window)
        reason[good & misfit] = MISFIT
        good = reason == OK
    if reference is not None:
        s_ref, f_ref = reference
    elif good.sum() >= 5:
        s_ref, f_ref = float(np.median(s[good])), float(np.median(flux[good]))
    else:
        return
    reason[(reason == OK) & (np.abs(s - s_ref) > cfg.size_tolerance * s_ref)] = SIZE
    lo, hi = cfg.flux_range
    reason[(reason == OK) & ((flux < lo * f_ref) | (flux > hi * f_ref))] = FLUX


def _measure_numpy(
    image: Image, c: Array, cfg: DetectorConfig
) -> tuple[DotMeasurements, NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """Measure one window per centre; returns the measurements, each ring's noise σ, fit residual and background
    gradient left after the fit (DN).

    The reference, in vectorised numpy (float32 window arithmetic), of the compiled per-window step
    (:func:`tankside.pipeline.stereo.kernels.refine_windows`, one pass per window with the GIL released)."""
    n = len(c)
    h, w = image.shape
    half = cfg.window // 2
    reason = np.zeros(n, dtype=np.int8)
    ok_num = np.all(np.isfinite(c), axis=1)
    ci = np.where(ok_num[:, None], np.rint(np.where(ok_num[:, None], c, 0)), 0).astype(np.int64)
    inside = (ci[:, 0] >= half) & (ci[:, 0] < w - half) & (ci[:, 1] >= half) & (ci[:, 1] < h - half)
    reason[~(inside & ok_num)] = BORDER
    xi = np.clip(ci[:, 0], half, w - 1 - half)
    yi = np.clip(ci[:, 1], half, h - 1 - half)
    off = np.arange(-half, half + 1)
    flat_off = (off[:, None] * w + off[None, :]).ravel()
    idx = (yi * w + xi)[:, None] + flat_off[None, :]
    win = cfg.window
    patches = image.reshape(-1).take(idx).astype(np.float32).reshape(n, win, win)

    sat = patches.reshape(n, -1).max(axis=1) >= _saturation(image, cfg)
    reason[(reason == OK) & sat] = SATURATED

    ring = np.concatenate([patches[:, 0, :], patches[:, -1, :], patches[:, 1:-1, 0], patches[:, 1:-1, -1]], axis=1)
    # Background: median of the four sides' means (a blob touching one side cannot bias it), cheap to compute.
    sides = np.stack(
        [patches[:, 0, :].mean(axis=1), patches[:, -1, :].mean(axis=1), patches[:, :, 0].mean(axis=1),
         patches[:, :, -1].mean(axis=1)],
        axis=1,
    )  # fmt: skip
    bg = 0.5 * (sides.sum(axis=1) - sides.max(axis=1) - sides.min(axis=1))
    noise = np.maximum(1.2533 * np.abs(ring - bg[:, None]).mean(axis=1), 0.5)  # mean abs dev → σ
    f = patches - bg[:, None, None]
    peak = f[:, half - 1 : half + 2, half - 1 : half + 2].max(axis=(1, 2))
    snr = peak / noise
    reason[(reason == OK) & (snr < cfg.min_snr)] = FAINT

    # Initial centre: moment centroid of the part above 3 σ.
    g = off.astype(np.float32)
    ones = np.ones((n, len(g)), dtype=np.float32)
    fp = np.where(f > 3 * noise[:, None, None], f, np.float32(0.0))
    _, cx, cy, vxx, vyy, vxy = _moments(fp, ones, ones, g)
    s2_max = np.float32(cfg.max_sigma_px**2)
    s = np.sqrt(np.clip((vxx + vyy) / 2, 0.25, s2_max))
    sw = np.full(n, cfg.weight_sigma_px, dtype=np.float32) if cfg.weight_sigma_px else s.copy()
    for it in range(cfg.iterations):
        wx = np.exp(-((g[None, :] - cx[:, None]) ** 2) / (2 * sw[:, None] ** 2))  # (N, W) separable
        wy = np.exp(-((g[None, :] - cy[:, None]) ** 2) / (2 * sw[:, None] ** 2))
        _, mx, my, vxx, vyy, vxy = _moments(f, wx, wy, g)
        v = np.clip((vxx + vyy) / 2, 0.05, None)
        # Spot width from the weighted variance: v = s² sw² / (s² + sw²).
        s2 = np.where(sw**2 - v > 1e-3, v * sw**2 / np.maximum(sw**2 - v, 1e-3), s2_max)
        gain = (s2 + sw**2) / sw**2
        cx = np.clip(cx + (mx - cx) * gain, -half + 1.0, half - 1.0)
        cy = np.clip(cy + (my - cy) * gain, -half + 1.0, half - 1.0)
        s = np.sqrt(np.clip(s2, 0.05, s2_max))
        if cfg.weight_sigma_px is None and it == 0:
            sw = s.copy()
    # Misfit: residual energy after the best Gaussian of width s at the final centre, in noise units.
    ws = np.maximum(s, np.float32(0.3))
    gxs = np.exp(-((g[None, :] - cx[:, None]) ** 2) / (2 * ws[:, None] ** 2))
    gys = np.exp(-((g[None, :] - cy[:, None]) ** 2) / (2 * ws[:, None] ** 2))
    fg = np.matmul(gys[:, None, :], np.matmul(f, gxs[:, :, None]))[:, 0, 0]
    gg = (gxs**2).sum(axis=1) * (gys**2).sum(axis=1)
    resid = np.clip((f * f).reshape(n, -1).sum(axis=1) - fg * fg / gg, 0, None)
    # Background gradient left after the fitted spot (opposite sides' mean residual difference).
    amp = fg / gg
    sxw, syw = gxs.sum(axis=1), gys.sum(axis=1)
    dx = (f[:, :, -1].sum(axis=1) - f[:, :, 0].sum(axis=1) - amp * (gxs[:, -1] - gxs[:, 0]) * syw) / win
    dy = (f[:, -1, :].sum(axis=1) - f[:, 0, :].sum(axis=1) - amp * (gys[:, -1] - gys[:, 0]) * sxw) / win
    grad = np.maximum(np.abs(dx), np.abs(dy)).astype(np.float32)
    # Elongation from the weighted covariance (last iteration's weights).
    tr, det = vxx + vyy, vxx * vyy - vxy**2
    disc = np.sqrt(np.clip(tr**2 / 4 - det, 0, None))
    l1, l2 = tr / 2 + disc, np.clip(tr / 2 - disc, 1e-9, None)
    elong = (1 - l2 / np.maximum(l1, 1e-9)).astype(np.float64)
    s = s.astype(np.float64)
    flux = f.sum(axis=(1, 2)).astype(np.float64)
    reason[(reason == OK) & (elong > cfg.max_elongation)] = SHAPE

    uv = np.column_stack([xi + cx.astype(np.float64), yi + cy.astype(np.float64)]).astype(np.float64)
    m = DotMeasurements(uv=uv, sigma=s, flux=flux, peak_snr=snr.astype(np.float64), elongation=elong, reason=reason)
    return m, noise, resid, grad


def _moments(
    f: NDArray[np.float32], wx: NDArray[np.float32], wy: NDArray[np.float32], g: NDArray[np.float32]
) -> tuple[NDArray[np.float32], ...]:
    """Weighted moments of patches f (N, W, W) with separable weights wy (N, W) ⊗ wx (N, W) on offsets g (W,).

    Returns m0, mean x, mean y, var x, var y, cov xy (each (N,)), computed as two batched matrix
    products (much faster than reductions over the patch axes).
    """
    G = np.stack([np.ones_like(g), g, g * g], axis=1)  # (W, 3): powers of the offsets
    wxs = wx[:, :, None] * G[None, :, :]  # (N, W, 3)
    wys = wy[:, None, :] * G.T[None, :, :]  # (N, 3, W)
    B = np.matmul(wys, np.matmul(f, wxs))  # (N, 3, 3): B[i, j] = Σ y^i x^j w f
    m0 = B[:, 0, 0]
    m0s = np.where(np.abs(m0) > 1e-9, m0, np.float32(1e-9))
    mx = B[:, 0, 1] / m0s
    my = B[:, 1, 0] / m0s
    return m0, mx, my, B[:, 0, 2] / m0s - mx**2, B[:, 2, 0] / m0s - my**2, B[:, 1, 1] / m0s - mx * my


def find_candidates(image: Image, cfg: DetectorConfig = DetectorConfig()) -> Array:
    """Candidate dot positions (N, 2) px in the whole frame: pixels above local background + threshold,
    grouped in connected components of plausible size (glare and large blobs dropped)."""
    _check_image(image)
    img = image
    k = cfg.background_box_px | 1
    bg = cv2.blur(img, (k, k))
    diff = cv2.subtract(img, bg)
    signed = img[::7, ::7].astype(np.float32) - bg[::7, ::7].astype(np.float32)
    noise = max(1.4826 * float(np.median(np.abs(signed - np.median(signed)))), 0.5)
    level = max(5.0 * noise, 3.0) if img.dtype == np.uint8 else max(5.0 * noise, 3.0 * 257)
    mask = (diff > level).astype(np.uint8)
    n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return np.zeros((0, 2))
    area = stats[1:, cv2.CC_STAT_AREA]
    bw = stats[1:, cv2.CC_STAT_WIDTH]
    bh = stats[1:, cv2.CC_STAT_HEIGHT]
    keep = (area >= 2) & (area <= cfg.max_candidate_area_px) & (bw < cfg.window) & (bh < cfg.window)
    return np.asarray(cents[1:][keep], dtype=np.float64)


def detect_dots(image: Image, cfg: DetectorConfig = DetectorConfig()) -> DotMeasurements:
    """Find and measure every dot in a frame; returns accepted and rejected windows (see ``reason``).

    Two candidates converging on one spot keep the first and mark the other ``duplicate``.
    """
    cands = find_candidates(image, cfg)
    m = refine_dots(image, cands, cfg)
    if len(m.uv) > 1:
        from tankside.pipeline.stereo.kernels import later_of_close_pairs

        good = np.flatnonzero(m.ok)
        if len(good) > 1:
            # the later point of every pair closer than 2 px (what cKDTree.query_pairs(2.0) gives, sweep-sorted)
            m.reason[good[later_of_close_pairs(np.ascontiguousarray(m.uv[good]), 2.0)]] = DUPLICATE
    return m
