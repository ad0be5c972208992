"""Threads writing and reading NetCDF files at once through Tankside's writers and readers.

Run as a script (``python nc_stress.py [nolock]``) so that a crash of the netCDF/HDF5 libraries shows as the
child's exit status instead of killing the test session.  ``nolock`` swaps the process-wide lock for a no-op to
show the test can fail (it segfaults within seconds here).
"""

from __future__ import annotations

import contextlib
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np
import tankside.sessions.products.surface_nc as surface_nc
import tankside.sessions.wec.tracks_nc as tracks_nc
from tankside.pipeline.wec.markers import MarkerTracks


def main(no_lock: bool) -> int:
    if no_lock:
        tracks_nc.NC_LOCK = surface_nc.NC_LOCK = contextlib.nullcontext()  # type: ignore[assignment]
    root = Path(tempfile.mkdtemp(prefix="tankside-nc-"))
    T, N = 200, 4
    tr = MarkerTracks(
        t_s=np.arange(T) / 100.0,
        xyz=np.random.default_rng(0).normal(size=(T, N, 3)),
        residual_px=np.zeros((T, N)),
        uv=np.zeros((T, 2, N, 2)),
        status=np.zeros((T, N), np.int8),
        names=[f"M{k}" for k in range(N)],
    )
    errors: list[str] = []

    def tracks_worker(k: int) -> None:
        try:
            for _ in range(30):
                back = tracks_nc.read_tracks(tracks_nc.write_tracks(root / f"t{k}.nc", tr))
                if not np.array_equal(back.xyz, tr.xyz):
                    errors.append(f"tracks {k}: read back differs")
        except Exception as exc:  # reported through the exit status
            errors.append(repr(exc))

    def surface_worker(k: int) -> None:
        try:
            for _ in range(5):
                with surface_nc.SurfaceWriter(root / f"s{k}.nc", 27, 50, 100.0, {}) as w:
                    for _ in range(40):
                        w.append(np.zeros((27, 50, 3)), np.zeros((27, 50)), np.array([1, 1]), 1, 0)
        except Exception as exc:  # reported through the exit status
            errors.append(repr(exc))

    threads = [threading.Thread(target=tracks_worker, args=(k,)) for k in range(4)]
    threads += [threading.Thread(target=surface_worker, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(f"{len(errors)} errors: {errors[:3]}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(len(sys.argv) > 1 and sys.argv[1] == "nolock"))
