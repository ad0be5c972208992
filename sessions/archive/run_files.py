"""The files of one run directory, named in one place (every reader and writer of a run uses these names).

::

    runs/<session>/<run>/
        run.json           settings, camera settings, estimate, rig (pids, wave, body), written once at start
        journal.jsonl      frames, drops, probe samples, motor and board events, stop (CRC per line, append-only)
        raw.zarr           the raw frames (or decimated frames and dot centroids in dots mode)
        calibration.json   the stereo rig the run was recorded with
        surface.nc         reconstructed grid points (time, row, col), NetCDF, written whole then renamed
        probes.csv         probe samples as a table
        products.json      manifest: products and the key they were made with (method version, frames)
        PRODUCTS.nc        wave analysis of a regular-wave run (η, amplitude and phase maps)
        tracks.nc          marker tracks and rigid-body motion of a floating body
        live_last_xyz.npy  the last live reconstruction (the 3D view's surface after the run)
        .space_reserve     1 MiB kept back while recording, deleted first at the end (archive/reserve.py)
"""

from __future__ import annotations

RUN_JSON = "run.json"
JOURNAL = "journal.jsonl"
RAW = "raw.zarr"
CALIBRATION = "calibration.json"
SURFACE = "surface.nc"
PROBES = "probes.csv"
MANIFEST = "products.json"
PRODUCTS = "PRODUCTS.nc"
TRACKS = "tracks.nc"
LIVE_LAST = "live_last_xyz.npy"
RESERVE = ".space_reserve"
