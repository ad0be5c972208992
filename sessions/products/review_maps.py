"""The Review page's map figures of a run, drawn from its ``PRODUCTS.nc`` and kept in its ``maps/`` cache.

:func:`draw_map` draws one (``kind`` in :data:`MAP_FIGURES`) as a PNG; :func:`premake_maps` draws the ones
of a run (amplitude, phase, XTZ, and the RAO against its reference run when it has one) when its products are
made, so the Review page's first view of a run is a file read (0.1 ms) instead of a matplotlib drawing (0.3–0.4 s
each, plus 0.7 s of imports).  A reference chosen or remade later gives the RAO a new key (``map_cache``): it is
drawn on its first view then.
Axes: node positions, mm, from the products' ``x0``/``y0`` (mean per column/row).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from tankside.sessions.products import map_cache
from tankside.sessions.products.nc_lock import NC_LOCK

MAP_FIGURES = ("amplitude", "phase", "xtz", "rao")
PREMADE = ("amplitude", "phase", "xtz")  # and "rao" when a reference's products are given


def node_axis(v: np.ndarray, axis: int) -> np.ndarray:
    """Mean node coordinate (mm) per column (axis 0) or row (axis 1) of a (row, col) map; a column or row with no
    valid node is filled from a straight-line fit of the others, so the figure axes are finite and monotonic."""
    ok = np.isfinite(v)
    n = ok.sum(axis=axis)
    m = np.where(n > 0, np.where(ok, v, 0.0).sum(axis=axis) / np.maximum(n, 1), np.nan)
    good = np.flatnonzero(np.isfinite(m))
    idx = np.arange(m.size, dtype=np.float64)
    if good.size == 0:
        return idx
    if good.size == 1:
        return m[good[0]] + idx - good[0]
    fit = np.polyval(np.polyfit(good, m[good], 1), idx)  # grid rows/columns are near-evenly spaced
    return np.where(np.isfinite(m), m, fit)


def draw_map(kind: str, products: Path, rao: Any = None) -> bytes:
    """The PNG of map ``kind`` of the products file ``products``; ``rao`` is the RAO dataset (``kind`` "rao")."""
    import xarray as xr
    from tankside.sessions.products import figures

    if kind not in MAP_FIGURES:
        raise ValueError(f"map {kind!r} is not one of {', '.join(MAP_FIGURES)}")
    with NC_LOCK, xr.open_dataset(products) as ds:
        amp, phase = ds["amplitude"].values, ds["phase"].values
        x0, y0, freq = ds["x0"].values, ds["y0"].values, float(ds.attrs.get("freq_hz", 0.0))
        eta = ds["eta"].values[:, amp.shape[0] // 2, :] if kind == "xtz" else None
        t = ds["time"].values
    with tempfile.TemporaryDirectory(prefix="tankside-fig-") as tmp:
        out = Path(tmp) / f"{kind}.png"
        xs, ys = node_axis(x0, 0), node_axis(y0, 1)
        gx, gy = np.meshgrid(xs, ys)
        if kind == "amplitude":
            figures.amplitude_map(gx, gy, amp, out, freq_hz=freq)
        elif kind == "phase":
            figures.phase_contours(gx, gy, phase, out)
        elif kind == "xtz":
            figures.xtz_figure(xs, t, eta, out, row=amp.shape[0] // 2)
        else:
            if rao is None:
                raise ValueError("the RAO map needs the RAO dataset (the run against its reference)")
            figures.rao_figure(rao.assign(x0=(("row", "col"), gx), y0=(("row", "col"), gy)), out)
        return out.read_bytes()


def premake_maps(run_dir: Path, products: Path, reference: Path | None = None) -> list[str]:
    """Draw and cache the :data:`PREMADE` maps of the run in ``run_dir`` from its ``products`` (``PRODUCTS.nc``),
    and its RAO against ``reference`` (the reference run's) when given; the kinds drawn (no products file: []).
    A figure that cannot be drawn (a reference at another frequency, grids that do not match) is left to its
    first view, which says why."""
    from tankside.pipeline.errors import PipelineError
    from tankside.sessions.errors import SessionsError

    if not Path(products).exists():
        return []
    kinds = [*PREMADE, *(["rao"] if reference is not None and Path(reference).exists() else [])]
    done = []
    for kind in kinds:
        sources = [products, *([Path(reference)] if kind == "rao" and reference is not None else [])]
        key = map_cache.map_key(kind, sources)  # the route's key: the same sources
        if map_cache.cached_map(run_dir, kind, key) is not None:
            done.append(kind)
            continue
        try:
            rao = rao_of(products, sources[-1]) if kind == "rao" else None
            png = draw_map(kind, products, rao)
        except (KeyError, ValueError, OSError, PipelineError, SessionsError):
            continue
        map_cache.store_map(run_dir, kind, key, png)
        done.append(kind)
    return done


def rao_of(products: Path, reference: Path) -> Any:
    """The RAO dataset of ``products`` against the ``reference`` run's, at the products' own frequency (the one RAO,
    :func:`~tankside.sessions.products.wave_analysis.rao_files`)."""
    import xarray as xr
    from tankside.sessions.products.wave_analysis import rao_files

    with NC_LOCK, xr.open_dataset(products) as ds:
        freq = float(ds.attrs.get("freq_hz", 0.0))
    return rao_files(products, reference, freq)


__all__ = ["MAP_FIGURES", "PREMADE", "draw_map", "node_axis", "premake_maps", "rao_of"]
