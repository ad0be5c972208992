"""Wall reflection in a short flume (thesis §2.3.3, eq. 2.26–2.41).

X is measured from the wavemaker; the reflecting wall stands at ``flume_length_mm``; the region of
interest (ROI) spans ``roi_x0_mm..roi_x1_mm``.  A wave front leaving the wavemaker at ``t_start_s``
travels at celerity c, reflects at the wall and comes back:

* reflection first reaches the ROI (its downstream edge) at ``t_ref = t_start + (2L − x1) / c``;
* it fills the ROI at ``t_full = t_start + (2L − x0) / c``  (eq. 2.31–2.32 with x0 = 0, x1 = L_ROI);
* the incident front covers the whole ROI at ``t_inc = t_start + x1 / c``.

The reflection-free window for the whole ROI is ``[t_inc + settle_periods / f, t_ref]``.  ``c`` is
the linear group celerity for the depth (energy front) unless ``celerity="shallow"`` (√(g h), eq. 2.26)
or ``"phase"`` is asked for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tankside.pipeline.errors import AnalysisError
from tankside.pipeline.waves.dispersion import group_celerity, phase_celerity, shallow_celerity


@dataclass(frozen=True)
class ReflectionTimes:
    """Arrival times (s) and the reflection-free window for one frequency."""

    celerity_mm_s: float
    t_incident_s: float
    t_ref_s: float
    t_full_s: float
    window_s: tuple[float, float]
    reflected_fraction: float | None


def reflection_times(
    flume_length_mm: float,
    roi_x0_mm: float,
    roi_x1_mm: float,
    depth_mm: float,
    freq_hz: float,
    t_start_s: float = 0.0,
    settle_periods: float = 1.0,
    celerity: str = "group",
    record_s: float | None = None,
) -> ReflectionTimes:
    """Reflection arrival times at the ROI and the reflection-free window (see module docstring).

    ``reflected_fraction`` is Γ = (t_rec − t_ref)/t_rec (eq. 2.33) when ``record_s`` is given.
    """
    if not 0 <= roi_x0_mm < roi_x1_mm <= flume_length_mm:
        raise AnalysisError(f"ROI {roi_x0_mm:g}..{roi_x1_mm:g} mm must lie inside the flume 0..{flume_length_mm:g} mm")
    if celerity == "group":
        c = float(group_celerity(freq_hz, depth_mm))
    elif celerity == "phase":
        c = float(phase_celerity(freq_hz, depth_mm))
    elif celerity == "shallow":
        c = float(shallow_celerity(depth_mm))
    else:
        raise AnalysisError(f"celerity {celerity!r} unknown (group, phase, shallow)")
    t_inc = t_start_s + roi_x1_mm / c
    t_ref = t_start_s + (2.0 * flume_length_mm - roi_x1_mm) / c
    t_full = t_start_s + (2.0 * flume_length_mm - roi_x0_mm) / c
    w0 = t_inc + settle_periods / freq_hz
    frac = None if record_s is None else max(0.0, (record_s - t_ref) / record_s)
    return ReflectionTimes(c, t_inc, t_ref, t_full, (w0, t_ref), frac)


def phase_aligned_superposition(eta: np.ndarray, fs_hz: float, freq_hz: float, copies: int = 3) -> np.ndarray:
    """Eq. 2.38–2.39: mean of ``copies`` copies of η (T,...) shifted by D = ⌊fs/f⌋ frames.

    ``Z_sup(n) = (1/M) Σ_{m<M} Z(n + m D)``; the mean (not the thesis' plain sum) keeps the incident
    amplitude.  Assumptions: the incident wave is periodic in time at every node over the shifted
    span, and fs/f is (close to) an integer — otherwise copies are off by (fs/f − D) frames and the
    incident amplitude shrinks by |Σ e^{2πi m D f/fs}|/M.  A steady reflected wave of the same
    frequency is periodic too and is *not* cancelled; what is attenuated is a reflected packet that
    is present in only some of the shifted copies.  The last (M−1)·D frames are NaN.
    """
    if not 1 <= copies <= 3:
        raise AnalysisError(f"copies {copies} outside 1..3 (thesis: M <= 3)")
    d = int(np.floor(fs_hz / freq_hz))
    n = eta.shape[0]
    if (copies - 1) * d >= n:
        raise AnalysisError(f"{copies} copies shifted by {d} frames exceed the record of {n} frames")
    out = np.full(eta.shape, np.nan)
    span = n - (copies - 1) * d
    acc = np.zeros((span, *eta.shape[1:]))
    for m in range(copies):
        acc += eta[m * d : m * d + span]
    out[:span] = acc / copies
    return out


def neighbourhood_repair(eta: np.ndarray, threshold_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 2.41: replace anomalous nodes by the mean of their valid 3×3 neighbours, frame by frame.

    A node (T,R,C) is anomalous when NaN or when it departs from the median of its 8 neighbours by
    more than ``threshold_mm``.  Returns ``(eta_clean, repaired)`` with ``repaired`` a bool mask;
    nodes with no valid neighbour stay NaN (and are not flagged as repaired).
    """
    _, r, c = eta.shape
    pad = np.pad(eta, ((0, 0), (1, 1), (1, 1)), constant_values=np.nan)
    neigh = np.stack(
        [
            pad[:, 1 + dr : 1 + dr + r, 1 + dc : 1 + dc + c]
            for dr in (-1, 0, 1)
            for dc in (-1, 0, 1)
            if (dr, dc) != (0, 0)
        ],
        axis=0,
    )
    valid = np.isfinite(neigh)
    nv = valid.sum(axis=0)
    with np.errstate(invalid="ignore"):
        med = np.nanmedian(np.where(nv[None] > 0, neigh, 0.0), axis=0)
        bad = ~np.isfinite(eta) | (np.abs(eta - med) > threshold_mm)
    mean = np.where(nv > 0, np.nansum(neigh, axis=0) / np.maximum(nv, 1), np.nan)
    fix = bad & (nv > 0)
    out = np.where(fix, mean, eta)
    return out, fix
