"""Compiled kernels of the reconstruction's per-frame hot path (numba; compiled on first use, cached on disk).

Why numba: the detector touches only the pixels of ~1 350 small windows per image (0.1 MP of 3.1 MP),
a few hundred operations per pixel in all — about a millisecond of one core when every window is
measured in one pass of compiled code, while numpy spends most of its time creating and reducing the
dozens of temporary (N, 9, 9) arrays the vectorised form needs.  OpenCV has no primitive for a per-window
iterated weighted centroid; a C++ extension would need a compiler on every install and a build step in the
editable install.  numba (a wheel from PyPI) compiles the same arithmetic from this Python source on the
user's machine, once: the machine code is cached next to this file (``__pycache__``, or numba's user cache
when that is read-only), so only the first run after an install or an edit pays the compile (measured
≈ 10 s of CPU on the 2-core machine); every later process pays numba's own start (≈ 1 s of CPU, taken on a
thread while the first frames decode, see :func:`warm_up`).  The kernels release the GIL, so the two
cameras are measured on two threads and decoding threads run beside them.

Every kernel mirrors a numpy form kept as its reference (:func:`tankside.pipeline.stereo.detection._refine_numpy`,
:func:`.triangulation._triangulate_numpy`, ``scipy.spatial.cKDTree.query_pairs``); the results agree to float
rounding (float64 here, float32 in the reference's window arithmetic): reason codes identical, centres
within 1e-6 px on virtual-flume frames (tests/pipeline/stereo/test_detection.py).  Pixel centres are integer
coordinates, origin top-left; (u, v) = (column, row).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from llvmlite import binding as llvm
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic
from numpy.typing import NDArray

# The detector's reason codes (kept equal to .detection's; imported there from here would create a cycle).
_OK, _BORDER, _SATURATED, _FAINT, _SIZE, _FLUX, _SHAPE, _MISFIT = 0, 1, 2, 3, 4, 5, 6, 9

# nogil: the two cameras run on two threads; cache: compiled once per machine (next to this file);
# reassoc/contract let LLVM reorder the window sums (no NaN/inf assumptions, so isfinite tests stay valid).
_FAST = {"reassoc", "contract", "nsz"}
_jit = nb.njit(nogil=True, cache=True, fastmath=_FAST, error_model="numpy")
# small helpers of the window loop, inlined in numba's IR (no call, no reference counting of their array arguments)
_jit_inline = nb.njit(nogil=True, cache=True, fastmath=_FAST, error_model="numpy", inline="always")


# LLVM ≥ 15 has opaque pointers (the intrinsic is mangled on `ptr`); LLVM 14 (numba 0.60) on i8*.
_PREFETCH = "llvm.prefetch.p0" if llvm.llvm_version_info >= (15,) else "llvm.prefetch.p0i8"


@intrinsic
def _prefetch(typingctx, arr, i, j):
    """Hint the CPU to fetch the cache line holding arr[i, j] (a 2-D array; no bounds or wraparound: the caller
    passes a valid index); no effect on any result."""
    sig = types.void(arr, i, j)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1], args[2]], wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, _PREFETCH)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])  # read, keep in all caches, data
        return context.get_dummy_value()

    return sig, codegen


@_jit_inline
def _prefetch_window(image, c, jj, half):
    """Prefetch the rows of the window centred on c[jj] (if finite), clamped as :func:`_measure_into` does."""
    u0 = c[jj, 0]
    v0 = c[jj, 1]
    if not (math.isfinite(u0) and math.isfinite(v0)):
        return
    h = image.shape[0]
    w = image.shape[1]
    xi = min(max(int(np.rint(u0)), half), w - 1 - half)
    yi = min(max(int(np.rint(v0)), half), h - 1 - half)
    for y in range(yi - half, yi + half + 1):
        _prefetch(image, y, xi - half)  # type: ignore[call-arg]  # (typingctx is numba's, not an argument)
        _prefetch(image, y, xi + half)


@_jit_inline
def _gauss(g, c, k, e2k, out):
    """out[j] = exp(−(g[j] − c)² k) on unit-spaced offsets g, by a two-term recurrence (2 exp calls with the
    shared e2k = exp(−2k), not W)."""
    win = g.shape[0]
    if k > 2.0:  # narrow weights: the recurrence's first terms would underflow
        for j in range(win):
            out[j] = math.exp(-((g[j] - c) ** 2) * k)
        return
    d = g[0] - c
    wv = math.exp(-d * d * k)
    r = math.exp(-(2 * d + 1) * k)
    for j in range(win):
        out[j] = wv
        wv *= r
        r *= e2k


@_jit_inline
def _outer(wy, wx, out):
    """out (W·W,) ← wy ⊗ wx, row-major (the separable weights of a flattened window)."""
    win = wx.shape[0]
    for y in range(win):
        a = wy[y]
        for x in range(win):
            out[y * win + x] = a * wx[x]


@_jit
def _measure_into(image, c, slots, win, iterations, prm, uv, sig, flux, snr, elong, reason, noise, resid, grad):
    """Measure the windows centred on c (M, 2) px into row slots[j] of the output arrays (see refine_windows).

    prm = (weight_sigma (≤ 0: the spot's own width), min_snr, saturation, max_sigma, max_elongation).
    Each window is held flattened (W·W,), row-major, so the per-pixel passes are single loops LLVM vectorises;
    the moment sums use per-pixel offset tables (x, y, x², xy, y²).  The rows of the window 4 places ahead are
    prefetched: the loads of the image's bytes were a third of this loop's time (perf, 2048×1536 frames)."""
    weight_sigma, min_snr, saturation, max_sigma, max_elongation = prm[0], prm[1], prm[2], prm[3], prm[4]
    h = image.shape[0]
    w = image.shape[1]
    half = win // 2
    npx = win * win
    g = np.empty(win)
    for j in range(win):
        g[j] = j - half
    tx = np.empty(npx)
    ty = np.empty(npx)
    txx = np.empty(npx)
    txy = np.empty(npx)
    tyy = np.empty(npx)
    for y in range(win):
        for x in range(win):
            p = y * win + x
            tx[p] = g[x]
            ty[p] = g[y]
            txx[p] = g[x] * g[x]
            txy[p] = g[x] * g[y]
            tyy[p] = g[y] * g[y]
    f = np.empty(npx)
    wt = np.empty(npx)
    wx = np.empty(win)
    wy = np.empty(win)
    s2_max = max_sigma * max_sigma
    n_ring = 4 * win - 4
    last = (win - 1) * win
    n_c = c.shape[0]
    for jj in range(min(4, n_c)):
        _prefetch_window(image, c, jj, half)
    for jj in range(n_c):
        if jj + 4 < n_c:
            _prefetch_window(image, c, jj + 4, half)
        i = slots[jj]
        reason[i] = _OK
        u0 = c[jj, 0]
        v0 = c[jj, 1]
        finite = math.isfinite(u0) and math.isfinite(v0)
        xr = int(np.rint(u0)) if finite else 0
        yr = int(np.rint(v0)) if finite else 0
        if not (finite and half <= xr < w - half and half <= yr < h - half):
            reason[i] = _BORDER
        xi = min(max(xr, half), w - 1 - half)
        yi = min(max(yr, half), h - 1 - half)
        # Window, its maximum (saturation) and the four sides' means (background: median of the four).
        sub = image[yi - half : yi + half + 1, xi - half : xi + half + 1]
        for y in range(win):
            for x in range(win):
                f[y * win + x] = float(sub[y, x])
        vmax = -1.0
        for p in range(npx):
            vmax = max(vmax, f[p])
        if reason[i] == _OK and vmax >= saturation:
            reason[i] = _SATURATED
        top = 0.0
        bot = 0.0
        lef = 0.0
        rig = 0.0
        for j in range(win):
            top += f[j]
            bot += f[last + j]
            lef += f[j * win]
            rig += f[j * win + win - 1]
        top /= win
        bot /= win
        lef /= win
        rig /= win
        smax = max(max(top, bot), max(lef, rig))
        smin = min(min(top, bot), min(lef, rig))
        bg = 0.5 * (top + bot + lef + rig - smax - smin)
        dev = 0.0
        for j in range(win):
            dev += abs(f[j] - bg) + abs(f[last + j] - bg)
        for j in range(1, win - 1):
            dev += abs(f[j * win] - bg) + abs(f[j * win + win - 1] - bg)
        nz = max(1.2533 * dev / n_ring, 0.5)
        noise[i] = nz
        # Background-subtracted window, its sum and energy, and the moments of the part above 3 σ (the initial
        # centre), in one pass.
        total = 0.0
        energy = 0.0
        thr = 3.0 * nz
        p00 = 0.0
        p01 = 0.0
        p02 = 0.0
        p10 = 0.0
        p11 = 0.0
        p20 = 0.0
        for p in range(npx):
            q = f[p] - bg
            f[p] = q
            total += q
            energy += q * q
            qq = q if q > thr else 0.0
            p00 += qq
            p01 += qq * tx[p]
            p02 += qq * txx[p]
            p10 += qq * ty[p]
            p11 += qq * txy[p]
            p20 += qq * tyy[p]
        peak = -1e300
        for y in range(half - 1, half + 2):
            for x in range(half - 1, half + 2):
                peak = max(peak, f[y * win + x])
        snr[i] = peak / nz
        if reason[i] == _OK and snr[i] < min_snr:
            reason[i] = _FAINT
        # Initial centre: moment centroid of the part above 3 σ; then the iterated Gaussian-weighted centroid.
        p0s = p00 if abs(p00) > 1e-9 else 1e-9
        cx = p01 / p0s
        cy = p10 / p0s
        vxx = p02 / p0s - cx * cx
        vyy = p20 / p0s - cy * cy
        vxy = p11 / p0s - cx * cy
        s = math.sqrt(min(max((vxx + vyy) / 2, 0.25), s2_max))
        sw = weight_sigma if weight_sigma > 0 else s
        for it in range(iterations):
            k = 1.0 / (2 * sw * sw)
            e2k = math.exp(-2 * k)
            _gauss(g, cx, k, e2k, wx)
            _gauss(g, cy, k, e2k, wy)
            _outer(wy, wx, wt)
            m00 = 0.0
            m01 = 0.0
            m02 = 0.0
            m10 = 0.0
            m11 = 0.0
            m20 = 0.0
            for p in range(npx):
                fw = f[p] * wt[p]
                m00 += fw
                m01 += fw * tx[p]
                m02 += fw * txx[p]
                m10 += fw * ty[p]
                m11 += fw * txy[p]
                m20 += fw * tyy[p]
            m0s = m00 if abs(m00) > 1e-9 else 1e-9
            mx = m01 / m0s
            my = m10 / m0s
            vxx = m02 / m0s - mx * mx
            vyy = m20 / m0s - my * my
            vxy = m11 / m0s - mx * my
            v = max((vxx + vyy) / 2, 0.05)
            sw2 = sw * sw
            s2 = v * sw2 / max(sw2 - v, 1e-3) if sw2 - v > 1e-3 else s2_max
            gain = (s2 + sw2) / sw2
            cx = min(max(cx + (mx - cx) * gain, -half + 1.0), half - 1.0)
            cy = min(max(cy + (my - cy) * gain, -half + 1.0), half - 1.0)
            s = math.sqrt(min(max(s2, 0.05), s2_max))
            if weight_sigma <= 0 and it == 0:
                sw = s
        # Misfit: residual energy after the best Gaussian of width s at the final centre.
        ws = max(s, 0.3)
        k = 1.0 / (2 * ws * ws)
        e2k = math.exp(-2 * k)
        _gauss(g, cx, k, e2k, wx)
        _gauss(g, cy, k, e2k, wy)
        gxx = 0.0
        gyy = 0.0
        sx = 0.0
        sy = 0.0
        for j in range(win):
            gxx += wx[j] * wx[j]
            gyy += wy[j] * wy[j]
            sx += wx[j]
            sy += wy[j]
        _outer(wy, wx, wt)
        fg = 0.0
        for p in range(npx):
            fg += f[p] * wt[p]
        resid[i] = max(energy - fg * fg / (gxx * gyy), 0.0)
        # Background gradient left after the fitted spot: the difference of opposite sides' mean residuals (a
        # dot on the slope of a dust shadow, glare or a bubble's halo, whose centroid the slope pulls).
        amp = fg / (gxx * gyy)
        top = 0.0
        bot = 0.0
        lef = 0.0
        rig = 0.0
        for j in range(win):
            top += f[j]
            bot += f[last + j]
            lef += f[j * win]
            rig += f[j * win + win - 1]
        dx = (rig - lef - amp * (wx[win - 1] - wx[0]) * sy) / win
        dy = (bot - top - amp * (wy[win - 1] - wy[0]) * sx) / win
        grad[i] = max(abs(dx), abs(dy))
        tr = vxx + vyy
        det = vxx * vyy - vxy * vxy
        disc = math.sqrt(max(tr * tr / 4 - det, 0.0))
        l1 = tr / 2 + disc
        l2 = max(tr / 2 - disc, 1e-9)
        e = 1 - l2 / max(l1, 1e-9)
        elong[i] = e
        if reason[i] == _OK and e > max_elongation:
            reason[i] = _SHAPE
        sig[i] = s
        flux[i] = total
        uv[i, 0] = xi + cx
        uv[i, 1] = yi + cy


@_jit
def _alloc(n):
    return (
        np.empty((n, 2)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.zeros(n, dtype=np.int8),
        np.empty(n, dtype=np.float32),
        np.empty(n, dtype=np.float32),
        np.empty(n, dtype=np.float32),
    )


@_jit
def _median_of(x, keep, m):
    buf = np.empty(m)
    k = 0
    for i in range(x.shape[0]):
        if keep[i]:
            buf[k] = x[i]
            k += 1
    return np.median(buf[:k])


@_jit
def refine_windows(image, c, win, iterations, prm, consistency, ref, cons):
    """:func:`.detection.refine_dots` in one compiled pass: measure every window, measure again those whose dot
    lies more than 0.75 px from the window's centre (centred on the dot), then (``consistency``) the
    misfit, size and flux tests against the frame's medians or ``ref`` = (σ px, flux) when finite.

    prm = (weight_sigma (≤ 0: the spot's own width), min_snr, saturation, max_sigma, max_elongation);
    cons = (max_misfit, size_tolerance, flux_low, flux_high, max_gradient).  Returns uv (N, 2), sigma, flux,
    peak_snr, elongation (N,) float64, reason (N,) int8 and each window's ring noise σ, Gaussian-fit residual
    energy and background gradient left after the fit (DN: the larger opposite sides' mean difference) (N,)
    float32.
    """
    n = c.shape[0]
    out = _alloc(n)
    uv, sig, flux, _, _, reason, noise, resid, grad = out
    _measure_into(image, c, np.arange(n), win, iterations, prm, *out)
    again = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if reason[i] == _OK or reason[i] == _SHAPE:
            cu = c[i, 0] if math.isfinite(c[i, 0]) else 0.0
            cv = c[i, 1] if math.isfinite(c[i, 1]) else 0.0
            if max(abs(uv[i, 0] - np.rint(cu)), abs(uv[i, 1] - np.rint(cv))) > 0.75:
                again[m] = i
                m += 1
    if m:
        slots = again[:m].copy()
        c2 = np.empty((m, 2))
        for j in range(m):
            c2[j, 0] = uv[slots[j], 0]
            c2[j, 1] = uv[slots[j], 1]
        _measure_into(image, c2, slots, win, iterations, prm, *out)
    if not consistency:
        return out
    max_misfit, size_tol, flux_lo, flux_hi, max_grad = cons[0], cons[1], cons[2], cons[3], cons[4]
    good = reason == _OK
    n_good = int(good.sum())
    if n_good >= 5:
        noise_ref = _median_of(noise, good, n_good)
        scale = 1.0 / (win * win * noise_ref * noise_ref)
        chi = np.empty(n)
        for i in range(n):
            chi[i] = resid[i] * scale
        chi_ref = max(3.0, max_misfit * _median_of(chi, good, n_good))
        grad_ref = max_grad * noise_ref * math.sqrt(2.0 / win) if max_grad > 0 else np.inf
        for i in range(n):
            if good[i] and (chi[i] > chi_ref or noise[i] > max_misfit * noise_ref or grad[i] > grad_ref):
                reason[i] = _MISFIT
        good = reason == _OK
        n_good = int(good.sum())
    if math.isfinite(ref[0]) and math.isfinite(ref[1]):
        s_ref, f_ref = ref[0], ref[1]
    elif n_good >= 5:
        s_ref, f_ref = _median_of(sig, good, n_good), _median_of(flux, good, n_good)
    else:
        return out
    for i in range(n):
        if reason[i] == _OK:
            if abs(sig[i] - s_ref) > size_tol * s_ref:
                reason[i] = _SIZE
            elif flux[i] < flux_lo * f_ref or flux[i] > flux_hi * f_ref:
                reason[i] = _FLUX
    return out


@_jit
def triangulate2(P0, P1, U0, U1):
    """Linear DLT triangulation of N points seen by two cameras (P (3, 4), U (N, 2) ideal px, all finite).

    The same normal equations and Cramer's rule as :func:`.triangulation.triangulate` (refine=False);
    returns X (N, 3) mm (NaN for a singular system) and the RMS reprojection residual (N,) px.
    """
    n = U0.shape[0]
    X = np.empty((n, 3))
    res = np.empty(n)
    A = np.empty((4, 4))
    for i in range(n):
        for k in range(2):
            P = P0 if k == 0 else P1
            u = U0[i, 0] if k == 0 else U1[i, 0]
            v = U0[i, 1] if k == 0 else U1[i, 1]
            for j in range(4):
                A[2 * k, j] = u * P[2, j] - P[0, j]
                A[2 * k + 1, j] = v * P[2, j] - P[1, j]
        # MtM x = Mtb with M = A[:, :3], b = −A[:, 3]
        a00 = a01 = a02 = a11 = a12 = a22 = 0.0
        b0 = b1 = b2 = 0.0
        for r in range(4):
            m0, m1, m2, bb = A[r, 0], A[r, 1], A[r, 2], -A[r, 3]
            a00 += m0 * m0
            a01 += m0 * m1
            a02 += m0 * m2
            a11 += m1 * m1
            a12 += m1 * m2
            a22 += m2 * m2
            b0 += m0 * bb
            b1 += m1 * bb
            b2 += m2 * bb
        a10, a20, a21 = a01, a02, a12
        c0 = a11 * a22 - a12 * a21
        c1 = a10 * a22 - a12 * a20
        c2 = a10 * a21 - a11 * a20
        det = a00 * c0 - a01 * c1 + a02 * c2
        if not abs(det) > 1e-300:
            X[i, 0] = X[i, 1] = X[i, 2] = np.nan
            res[i] = np.nan
            continue
        x0 = (b0 * c0 - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)) / det
        x1 = (a00 * (b1 * a22 - a12 * b2) - b0 * c1 + a02 * (a10 * b2 - b1 * a20)) / det
        x2 = (a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * c2) / det
        X[i, 0] = x0
        X[i, 1] = x1
        X[i, 2] = x2
        e2 = 0.0
        for k in range(2):
            P = P0 if k == 0 else P1
            u = U0[i, 0] if k == 0 else U1[i, 0]
            v = U0[i, 1] if k == 0 else U1[i, 1]
            hx = P[0, 0] * x0 + P[0, 1] * x1 + P[0, 2] * x2 + P[0, 3]
            hy = P[1, 0] * x0 + P[1, 1] * x1 + P[1, 2] * x2 + P[1, 3]
            hz = P[2, 0] * x0 + P[2, 1] * x1 + P[2, 2] * x2 + P[2, 3]
            du = hx / hz - u
            dv = hy / hz - v
            e2 += du * du + dv * dv
        res[i] = math.sqrt(e2 / 2)
    return X, res


@_jit
def plane_lattice(ideal, Hpix_inv, Hlat_inv):
    """Ideal pixels (N, 2) → world plane (Hpix_inv: pixels → plane) → continuous lattice (col, row) (N, 2)."""
    n = ideal.shape[0]
    out = np.empty((n, 2))
    for i in range(n):
        u = ideal[i, 0]
        v = ideal[i, 1]
        hx = Hpix_inv[0, 0] * u + Hpix_inv[0, 1] * v + Hpix_inv[0, 2]
        hy = Hpix_inv[1, 0] * u + Hpix_inv[1, 1] * v + Hpix_inv[1, 2]
        hz = Hpix_inv[2, 0] * u + Hpix_inv[2, 1] * v + Hpix_inv[2, 2]
        X = hx / hz
        Y = hy / hz
        lx = Hlat_inv[0, 0] * X + Hlat_inv[0, 1] * Y + Hlat_inv[0, 2]
        ly = Hlat_inv[1, 0] * X + Hlat_inv[1, 1] * Y + Hlat_inv[1, 2]
        lz = Hlat_inv[2, 0] * X + Hlat_inv[2, 1] * Y + Hlat_inv[2, 2]
        out[i, 0] = lx / lz
        out[i, 1] = ly / lz
    return out


@_jit
def track_windows(image, last_uv, model_uv, w, h, win, iterations, prm, ref, cons):
    """Tracking step of one camera (:meth:`.reconstruction.Reconstructor._track`): each node's window centred on
    its last position (per coordinate: the grid model's where the last is NaN), nodes whose window lies inside
    the w × h image measured by :func:`refine_windows` (with the consistency tests).

    Returns the measured nodes' indices sel (M,) and refine_windows' eight arrays for them."""
    n = last_uv.shape[0]
    half = win // 2
    sel = np.empty(n, dtype=np.int64)
    c = np.empty((n, 2))
    m = 0
    for i in range(n):
        pu = last_uv[i, 0] if math.isfinite(last_uv[i, 0]) else model_uv[i, 0]
        pv = last_uv[i, 1] if math.isfinite(last_uv[i, 1]) else model_uv[i, 1]
        if pu >= half and pu < w - half and pv >= half and pv < h - half:
            sel[m] = i
            c[m, 0] = pu
            c[m, 1] = pv
            m += 1
    out = refine_windows(image, c[:m].copy(), win, iterations, prm, True, ref, cons)
    return sel[:m].copy(), out


@_jit
def verify_nodes(sel, uv, reason, Hpix_inv, Hlat_inv, cols, tol, n, reject):
    """Index check of tracked dots: each accepted dot (reason 0) back-projected (ideal pixels → plane → lattice,
    as :func:`plane_lattice`) must lie within ``tol`` of its own node sel[j] = row·cols + col.

    Returns node positions (n, 2) (NaN where not verified), the accepted count and the rejected count
    (quality rejections by the lookup table ``reject`` of reason codes, plus failed index checks)."""
    out = np.full((n, 2), np.nan)
    n_ok, rejected = verify_nodes_into(sel, uv, reason, Hpix_inv, Hlat_inv, cols, tol, reject, out)
    return out, n_ok, rejected


@_jit
def verify_nodes_into(sel, uv, reason, Hpix_inv, Hlat_inv, cols, tol, reject, out):
    """:func:`verify_nodes` into ``out`` (n, 2), which the caller has filled with NaN; returns (n_ok, rejected)."""
    n_ok = 0
    rejected = 0
    for j in range(sel.shape[0]):
        if reject[reason[j]]:
            rejected += 1
        if reason[j] != _OK:
            continue
        n_ok += 1
        u = uv[j, 0]
        v = uv[j, 1]
        hx = Hpix_inv[0, 0] * u + Hpix_inv[0, 1] * v + Hpix_inv[0, 2]
        hy = Hpix_inv[1, 0] * u + Hpix_inv[1, 1] * v + Hpix_inv[1, 2]
        hz = Hpix_inv[2, 0] * u + Hpix_inv[2, 1] * v + Hpix_inv[2, 2]
        X = hx / hz
        Y = hy / hz
        lx = Hlat_inv[0, 0] * X + Hlat_inv[0, 1] * Y + Hlat_inv[0, 2]
        ly = Hlat_inv[1, 0] * X + Hlat_inv[1, 1] * Y + Hlat_inv[1, 2]
        lz = Hlat_inv[2, 0] * X + Hlat_inv[2, 1] * Y + Hlat_inv[2, 2]
        node = sel[j]
        if math.hypot(lx / lz - node % cols, ly / lz - node // cols) < tol:
            out[node, 0] = u
            out[node, 1] = v
        else:
            rejected += 1
    return n_ok, rejected


@_jit
def track_camera(
    image, last_uv, model_uv, w, h, win, iterations, prm, ref, cons, Hpix_inv, Hlat_inv, cols, tol, reject, out
):
    """A camera's whole tracking step without lens distortion in one call: :func:`track_windows` then
    :func:`verify_nodes_into` into ``out`` (n, 2) (filled with NaN by the caller).

    Returns (dots accepted, candidates rejected, nodes verified, nodes that had a last position)."""
    n_prev = 0
    for i in range(last_uv.shape[0]):
        if math.isfinite(last_uv[i, 0]):
            n_prev += 1
    sel, m = track_windows(image, last_uv, model_uv, w, h, win, iterations, prm, ref, cons)
    n_ok, rejected = verify_nodes_into(sel, m[0], m[5], Hpix_inv, Hlat_inv, cols, tol, reject, out)
    n_found = 0
    for i in range(out.shape[0]):
        if math.isfinite(out[i, 0]):
            n_found += 1
    return n_ok, rejected, n_found, n_prev


@_jit_inline
def undistort_point(u, v, K, k, max_iter, eps):
    """Measured pixel (u, v) → ideal pixel: OpenCV's iterative undistortion (cv2.undistortPoints with
    ``criteria`` = (COUNT | EPS, max_iter, eps), R = None, P = K) for k (12,) = k1, k2, p1, p2, k3, k4, k5, k6,
    s1, s2, s3, s4 (no tilt): the same fixed-point steps, stopping test and fallback (a negative inverse radial
    factor returns the point unchanged in normalised coordinates).  Returns (u_ideal, v_ideal)."""
    fx = K[0, 0]
    fy = K[1, 1]
    cx = K[0, 2]
    cy = K[1, 2]
    ifx = 1.0 / fx
    ify = 1.0 / fy
    x0 = (u - cx) * ifx
    y0 = (v - cy) * ify
    x = x0
    y = y0
    error = np.inf
    j = 0
    while j < max_iter and not error < eps:
        r2 = x * x + y * y
        icdist = (1 + ((k[7] * r2 + k[6]) * r2 + k[5]) * r2) / (1 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2)
        if icdist < 0:
            x = x0
            y = y0
            break
        dx = 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x) + k[8] * r2 + k[9] * r2 * r2
        dy = k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y + k[10] * r2 + k[11] * r2 * r2
        x = (x0 - dx) * icdist
        y = (y0 - dy) * icdist
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        cdist = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6
        icdist2 = 1.0 / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6)
        xd = x * cdist * icdist2 + k[2] * 2 * x * y + k[3] * (r2 + 2 * x * x) + k[8] * r2 + k[9] * r4
        yd = y * cdist * icdist2 + k[2] * (r2 + 2 * y * y) + k[3] * 2 * x * y + k[10] * r2 + k[11] * r4
        error = math.sqrt((xd * fx + cx - u) ** 2 + (yd * fy + cy - v) ** 2)
        j += 1
    ww = 1.0 / (K[2, 0] * x + K[2, 1] * y + K[2, 2])
    return (K[0, 0] * x + K[0, 1] * y + K[0, 2]) * ww, (K[1, 0] * x + K[1, 1] * y + K[1, 2]) * ww


@_jit
def undistort_pixels(uv, K, k, max_iter, eps):
    """:func:`undistort_point` for each row of uv (N, 2); returns the ideal pixels (N, 2)."""
    out = np.empty_like(uv)
    for i in range(uv.shape[0]):
        out[i, 0], out[i, 1] = undistort_point(uv[i, 0], uv[i, 1], K, k, max_iter, eps)
    return out


@_jit
def track_camera_distorted(
    image, last_uv, model_uv, w, h, win, iterations, prm, ref, cons, Hpix_inv, Hlat_inv, cols, tol, reject, K, k,
    max_iter, eps, out, out_ideal,
):  # fmt: skip
    """:func:`track_camera` for a camera with lens distortion: each accepted dot undistorted by
    :func:`undistort_point` (K, k, max_iter, eps), its index checked on the ideal pixel, then measured pixels into
    ``out`` (n, 2) and ideal ones into ``out_ideal`` (n, 2) (both filled with NaN by the caller).

    Returns (dots accepted, candidates rejected, nodes verified, nodes that had a last position)."""
    n_prev = 0
    for i in range(last_uv.shape[0]):
        if math.isfinite(last_uv[i, 0]):
            n_prev += 1
    sel, m = track_windows(image, last_uv, model_uv, w, h, win, iterations, prm, ref, cons)
    uv = m[0]
    reason = m[5]
    n_ok = 0
    rejected = 0
    n_found = 0
    for j in range(sel.shape[0]):
        if reject[reason[j]]:
            rejected += 1
        if reason[j] != _OK:
            continue
        n_ok += 1
        iu, iv = undistort_point(uv[j, 0], uv[j, 1], K, k, max_iter, eps)
        hx = Hpix_inv[0, 0] * iu + Hpix_inv[0, 1] * iv + Hpix_inv[0, 2]
        hy = Hpix_inv[1, 0] * iu + Hpix_inv[1, 1] * iv + Hpix_inv[1, 2]
        hz = Hpix_inv[2, 0] * iu + Hpix_inv[2, 1] * iv + Hpix_inv[2, 2]
        X = hx / hz
        Y = hy / hz
        lx = Hlat_inv[0, 0] * X + Hlat_inv[0, 1] * Y + Hlat_inv[0, 2]
        ly = Hlat_inv[1, 0] * X + Hlat_inv[1, 1] * Y + Hlat_inv[1, 2]
        lz = Hlat_inv[2, 0] * X + Hlat_inv[2, 1] * Y + Hlat_inv[2, 2]
        node = sel[j]
        if math.hypot(lx / lz - node % cols, ly / lz - node // cols) < tol:
            out[node, 0] = uv[j, 0]
            out[node, 1] = uv[j, 1]
            out_ideal[node, 0] = iu
            out_ideal[node, 1] = iv
            n_found += 1
        else:
            rejected += 1
    return n_ok, rejected, n_found, n_prev


@_jit
def finish_pair(uv0, uv1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid):
    """:func:`finish_pair_ideal` for cameras without distortion (ideal pixels = measured)."""
    return finish_pair_ideal(uv0, uv1, uv0, uv1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid)


@_jit
def finish_pair_ideal(uv0, uv1, ideal0, ideal1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid):
    """End of a tracked pair (:meth:`.reconstruction.Reconstructor.process`), in place: each camera's last
    positions and missing counts (a node missing for ``lost_after`` frames forgets its last position), then the
    nodes seen by both cameras (finite in uv0 and uv1, the measured pixels) triangulated by :func:`triangulate2` from
    their ideal pixels ideal0, ideal1 into
    xyz (n, 3) mm and resid (n,) px, NaN where not seen by both or the residual exceeds ``max_res``.

    Returns (nodes kept, nodes rejected by the residual gate)."""
    n = uv0.shape[0]
    both = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        f0 = math.isfinite(uv0[i, 0])
        f1 = math.isfinite(uv1[i, 0])
        for k in range(2):
            uv = uv0 if k == 0 else uv1
            last = last0 if k == 0 else last1
            miss = miss0 if k == 0 else miss1
            if f0 if k == 0 else f1:
                miss[i] = 0
                last[i, 0] = uv[i, 0]
                last[i, 1] = uv[i, 1]
            else:
                miss[i] += 1
                if miss[i] >= lost_after:
                    last[i, 0] = np.nan
                    last[i, 1] = np.nan
        xyz[i, 0] = xyz[i, 1] = xyz[i, 2] = np.nan
        resid[i] = np.nan
        if f0 and f1:
            both[m] = i
            m += 1
    U0 = np.empty((m, 2))
    U1 = np.empty((m, 2))
    for j in range(m):
        i = both[j]
        U0[j, 0] = ideal0[i, 0]
        U0[j, 1] = ideal0[i, 1]
        U1[j, 0] = ideal1[i, 0]
        U1[j, 1] = ideal1[i, 1]
    X, res = triangulate2(P0, P1, U0, U1)
    kept = 0
    for j in range(m):
        if res[j] <= max_res:
            i = both[j]
            xyz[i, 0] = X[j, 0]
            xyz[i, 1] = X[j, 1]
            xyz[i, 2] = X[j, 2]
            resid[i] = res[j]
            kept += 1
    return kept, m - kept


@_jit
def finish_pair_checked(
    uv0, uv1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid, rows, cols, R, k_sigma, k_grow,
    floor, filters, variances,
):  # fmt: skip
    """:func:`finish_pair_checked_ideal` for cameras without distortion (ideal pixels = measured)."""
    return finish_pair_checked_ideal(
        uv0, uv1, uv0, uv1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid, rows, cols, R,
        k_sigma, k_grow, floor, filters, variances,
    )  # fmt: skip


@_jit
def finish_pair_checked_ideal(
    uv0, uv1, ideal0, ideal1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid, rows, cols, R,
    k_sigma, k_grow, floor, filters, variances,
):  # fmt: skip
    """:func:`finish_pair_ideal`, then (k_sigma > 0) the neighbour-consistency check of :func:`neighbour_outliers` on
    the (rows, cols) grid of Z, its outliers set to NaN in xyz and resid (in place) — the reconstruction's whole end of
    a tracked pair in one call.  Returns (nodes kept by the residual gate, nodes it rejected, outliers set to NaN)."""
    kept, bad = finish_pair_ideal(
        uv0, uv1, ideal0, ideal1, last0, last1, miss0, miss1, lost_after, P0, P1, max_res, xyz, resid
    )
    if k_sigma <= 0:
        return kept, bad, 0
    z = np.empty((rows, cols))
    for r in range(rows):
        for c in range(cols):
            z[r, c] = xyz[r * cols + c, 2]
    mask, _ = neighbour_outliers(z, R, k_sigma, k_grow, floor, filters, variances)
    inconsistent = 0
    for r in range(rows):
        for c in range(cols):
            if mask[r, c]:
                i = r * cols + c
                xyz[i, 0] = xyz[i, 1] = xyz[i, 2] = np.nan
                resid[i] = np.nan
                inconsistent += 1
    return kept, bad, inconsistent


@_jit
def _edge_class(r, n, R):
    """Where node r of n sits against the grid's edges: 0…R−1 (that far from the first edge), R (±R nodes on both
    sides), R+1…2R (2R − q from the last edge); −1 when the grid is too small for the classes to be distinct."""
    if n < 2 * R + 1:
        return -1
    if r < R:
        return r
    if r > n - 1 - R:
        return 2 * R - (n - 1 - r)
    return R


@_jit
def _loo_quadratic(z, use, r, c, R, filters, variances):
    """Leave-one-out prediction of z[r, c] from the usable nodes within ±R rows and columns by a quadratic in
    (row, col) offsets (a plane with 5–8 neighbours, as at a grid corner), and its variance factor
    1 + e0ᵀ(XᵀX)⁻¹e0; NaN with fewer than 5 neighbours.  A node whose whole (edge-clipped) neighbourhood is usable
    takes the precomputed filter of its edge class (see :func:`full_neighbourhood_filter`)."""
    rows, cols = z.shape
    W = 2 * R + 1
    i0, i1 = max(-R, -r), min(R, rows - 1 - r)
    j0, j1 = max(-R, -c), min(R, cols - 1 - c)
    qa = _edge_class(r, rows, R)
    qb = _edge_class(c, cols, R)
    if qa >= 0 and qb >= 0:
        complete = True
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                if (i != 0 or j != 0) and not use[r + i, c + j]:
                    complete = False
        if complete:
            q = qa * W + qb
            p = 0.0
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    if i != 0 or j != 0:
                        p += filters[q, (i + R) * W + (j + R)] * z[r + i, c + j]
            return p, variances[q]
    A = np.zeros((6, 6))
    b = np.zeros(6)
    m = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if (i == 0 and j == 0) or not use[r + i, c + j]:
                continue
            m += 1
            _accumulate(A, b, i, j, z[r + i, c + j])
    return _predict(A, b, m)


@_jit
def _accumulate(A, b, i, j, zz):
    x0, x1, x2, x3, x4, x5 = 1.0, float(i), float(j), float(i * i), float(i * j), float(j * j)
    xs = (x0, x1, x2, x3, x4, x5)
    for a in range(6):
        b[a] += xs[a] * zz
        for q in range(6):
            A[a, q] += xs[a] * xs[q]


@_jit
def _predict(A, b, m):
    """(prediction at offset 0, variance factor) of the fit whose normal equations A, b hold m points."""
    k = 6 if m >= 9 else 3  # a grid corner has 8 neighbours: a plane there
    if m < 5:
        return np.nan, np.nan
    e = _solve6(A, 0, k)
    if not math.isfinite(e[0]) or e[0] <= 0:
        return np.nan, np.nan
    p = 0.0
    for a in range(k):
        p += e[a] * b[a]
    return p, 1.0 + e[0]


@_jit
def _solve6(A, k, n):
    """(B⁻¹)[:, k] of the leading n × n block B of A (n ≤ 6) by Gaussian elimination with partial pivoting (NaN if
    singular)."""
    M = A[:n, :n].copy()
    y = np.zeros(n)
    y[k] = 1.0
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(M[r, col]) > abs(M[piv, col]):
                piv = r
        if abs(M[piv, col]) < 1e-12:
            y[:] = np.nan
            return y
        if piv != col:
            for q in range(n):
                M[col, q], M[piv, q] = M[piv, q], M[col, q]
            y[col], y[piv] = y[piv], y[col]
        for r in range(col + 1, n):
            f = M[r, col] / M[col, col]
            for q in range(col, n):
                M[r, q] -= f * M[col, q]
            y[r] -= f * y[col]
    for col in range(n - 1, -1, -1):
        acc = y[col]
        for q in range(col + 1, n):
            acc -= M[col, q] * y[q]
        y[col] = acc / M[col, col]
    return y


@_jit
def full_neighbourhood_filter(R):
    """The leave-one-out predictions of :func:`_loo_quadratic` for a node whose whole neighbourhood is usable, as
    filters: weights ((2R+1)², (2R+1)²) per edge class pair qa·(2R+1) + qb (see :func:`_edge_class`), own weight 0,
    and their variance factors ((2R+1)²,)."""
    W = 2 * R + 1
    filters = np.zeros((W * W, W * W))
    variances = np.zeros(W * W)
    for qa in range(W):
        for qb in range(W):
            i0, i1 = -min(R, qa), min(R, 2 * R - qa)
            j0, j1 = -min(R, qb), min(R, 2 * R - qb)
            A = np.zeros((6, 6))
            b = np.zeros(6)
            m = 0
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    if i != 0 or j != 0:
                        m += 1
                        _accumulate(A, b, i, j, 0.0)
            k = 6 if m >= 9 else 3
            e = _solve6(A, 0, k)
            q = qa * W + qb
            variances[q] = 1.0 + e[0]
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    if i != 0 or j != 0:
                        x = (1.0, float(i), float(j), float(i * i), float(i * j), float(j * j))
                        h = 0.0
                        for a in range(k):
                            h += e[a] * x[a]
                        filters[q, (i + R) * W + (j + R)] = h
    return filters, variances


@_jit
def _interior_predictions(z, use, R, filters):
    """The interior filter (edge classes R, R) applied to every node ±R inside the grid as one convolution over
    the usable nodes (column loops innermost: vectorised), and each such node's count of unusable neighbours."""
    rows, cols = z.shape
    W = 2 * R + 1
    q = R * W + R
    acc = np.zeros((rows, cols))
    cnt = np.zeros((rows, cols), dtype=np.int64)
    zu = np.zeros((rows, cols))
    miss = np.zeros((rows, cols), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            if use[r, c]:
                zu[r, c] = z[r, c]
            else:
                miss[r, c] = 1
    for r in range(R, rows - R):
        for i in range(-R, R + 1):
            for j in range(-R, R + 1):
                if i == 0 and j == 0:
                    continue
                wgt = filters[q, (i + R) * W + (j + R)]
                for c in range(R, cols - R):
                    acc[r, c] += wgt * zu[r + i, c + j]
                    cnt[r, c] += miss[r + i, c + j]
    return acc, cnt


@_jit
def neighbour_outliers(z, R, k_sigma, k_grow, floor, filters, variances):
    """Nodes (rows, cols) whose measured z departs from the quadratic surface through their neighbours (±R
    nodes, leave-one-out) by more than k_sigma robust σ of the frame's standardised departures (and by more than
    ``floor``, z's units), in two passes (the second without the first's outliers), plus the nodes next to one
    that depart by more than k_grow σ (a dust shadow or glare biases a few neighbouring dots alike).

    Returns the boolean mask and the robust σ (z's units)."""
    rows, cols = z.shape
    ok = np.empty((rows, cols), dtype=np.bool_)
    for r in range(rows):
        for c in range(cols):
            ok[r, c] = math.isfinite(z[r, c])
    bad = np.zeros((rows, cols), dtype=np.bool_)
    u = np.full((rows, cols), np.nan)
    dev = np.full((rows, cols), np.nan)
    sigma = np.nan
    for p in range(2):
        if p == 1 and not bad.any():
            break
        use = ok & ~bad
        acc, cnt = _interior_predictions(z, use, R, filters)
        v_in = variances[R * (2 * R + 1) + R]
        n = 0
        buf = np.empty(rows * cols)
        for r in range(rows):
            for c in range(cols):
                if not ok[r, c]:
                    continue
                if p == 1:  # only where a first-pass outlier was in the neighbourhood
                    near = False
                    for i in range(max(-R, -r), min(R, rows - 1 - r) + 1):
                        for j in range(max(-R, -c), min(R, cols - 1 - c) + 1):
                            if bad[r + i, c + j] and (i != 0 or j != 0):
                                near = True
                    if not near:
                        continue
                if R <= r < rows - R and R <= c < cols - R and cnt[r, c] == 0:
                    pred, var = acc[r, c], v_in
                else:
                    pred, var = _loo_quadratic(z, use, r, c, R, filters, variances)
                if math.isfinite(pred):
                    dev[r, c] = z[r, c] - pred
                    u[r, c] = dev[r, c] / math.sqrt(var)
                else:
                    dev[r, c] = np.nan
                    u[r, c] = np.nan
        if p == 0:
            for r in range(rows):
                for c in range(cols):
                    if math.isfinite(u[r, c]):
                        buf[n] = abs(u[r, c])
                        n += 1
            if n < 20:
                return bad, sigma
            sigma = np.median(buf[:n]) / 0.6745
        for r in range(rows):
            for c in range(cols):
                bad[r, c] = math.isfinite(u[r, c]) and abs(u[r, c]) > k_sigma * sigma and abs(dev[r, c]) > floor
    grown = bad.copy()
    for r in range(rows):
        for c in range(cols):
            if bad[r, c] or not math.isfinite(u[r, c]) or abs(u[r, c]) <= k_grow * sigma or abs(dev[r, c]) <= floor:
                continue
            if (
                (r > 0 and bad[r - 1, c])
                or (r < rows - 1 and bad[r + 1, c])
                or (c > 0 and bad[r, c - 1])
                or (c < cols - 1 and bad[r, c + 1])
            ):
                grown[r, c] = True
    return grown, sigma


@_jit
def later_of_close_pairs(uv, r):
    """Boolean mask (N,): point j has an earlier point i < j within distance r (≤ r) — the second members of
    ``scipy.spatial.cKDTree(uv).query_pairs(r)``.  A sweep over the points sorted by u: O(N log N)."""
    n = uv.shape[0]
    order = np.argsort(uv[:, 0])
    later = np.zeros(n, dtype=np.bool_)
    r2 = r * r
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            j = order[b]
            du = uv[j, 0] - uv[i, 0]
            if du > r:
                break
            dv = uv[j, 1] - uv[i, 1]
            if du * du + dv * dv <= r2:
                later[max(i, j)] = True
    return later


def warm_up(dtypes: tuple[type, ...] = (np.uint8, np.uint16), step_path: bool = True) -> None:
    """Compile (or load from the on-disk cache) the kernels for the image types ``dtypes``, so the first frame
    of a run is not slowed by compilation; cheap once cached (≈ 0.8 s of numba's start, then ≈ 10–60 ms a kernel).
    ``step_path`` also loads the step-by-step tracking kernels (the reference path, tilted lens models); the default
    loads everything (``make`` compiles them all at install)."""
    c = np.array([[10.0, 10.0]])
    prm = np.array([0.0, 8.0, 254.0, 3.0, 0.35])
    nan2 = np.array([np.nan, np.nan])
    cons = np.array([1.7, 0.2, 0.4, 2.5, 4.0])
    lut = np.zeros(256, dtype=np.bool_)
    P = np.eye(3, 4)
    U = np.ones((1, 2))
    for dt in dtypes:
        img: np.ndarray = np.zeros((21, 21), dtype=dt)
        refine_windows(img, c, 9, 2, prm, True, nan2, cons)
        out2 = np.full((1, 2), np.nan)
        track_camera(img, c, c, 21, 21, 9, 2, prm, nan2, cons, np.eye(3), np.eye(3), 50, 0.3, lut, out2)
        track_camera_distorted(img, c, c, 21, 21, 9, 2, prm, nan2, cons, np.eye(3), np.eye(3), 50, 0.3, lut,
                               np.eye(3), np.zeros(12), 40, 1e-10, out2, out2.copy())  # fmt: skip
        if step_path:
            sel, out = track_windows(img, c, c, 21, 21, 9, 2, prm, nan2, cons)
            verify_nodes(sel, out[0], out[5], np.eye(3), np.eye(3), 50, 0.3, 1, lut)
    triangulate2(P, P, U, U)
    later_of_close_pairs(np.zeros((2, 2)), 2.0)
    if step_path:
        plane_lattice(U, np.eye(3), np.eye(3))
    h, v = full_neighbourhood_filter(2)
    if step_path:
        neighbour_outliers(np.zeros((5, 5)), 2, 3.5, 2.5, 0.05, h, v)
        finish_pair(U, U, U.copy(), U.copy(), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), 3, P, P, 1.0,
                    np.empty((1, 3)), np.empty(1))  # fmt: skip
    finish_pair_checked_ideal(
        U, U, U, U, U.copy(), U.copy(), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), 3, P, P, 1.0,
        np.empty((1, 3)), np.empty(1), 1, 1, 2, 3.5, 2.5, 0.05, h, v,
    )  # fmt: skip
    if step_path:
        finish_pair_checked(
            U, U, U.copy(), U.copy(), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64), 3, P, P, 1.0,
            np.empty((1, 3)), np.empty(1), 1, 1, 2, 3.5, 2.5, 0.05, h, v,
        )  # fmt: skip


FloatArray = NDArray[np.float64]
__all__ = [
    "finish_pair",
    "finish_pair_checked",
    "finish_pair_checked_ideal",
    "finish_pair_ideal",
    "full_neighbourhood_filter",
    "later_of_close_pairs",
    "neighbour_outliers",
    "plane_lattice",
    "refine_windows",
    "track_camera",
    "track_camera_distorted",
    "track_windows",
    "triangulate2",
    "undistort_pixels",
    "verify_nodes",
    "verify_nodes_into",
    "warm_up",
]
