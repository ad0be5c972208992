"""The station makes a recorded run's products in a child process (:mod:`tankside.sessions.reconstruct.run_products`).

In the station's own process the reconstruction of a 60 s, 100 fps run took 9 min under load (a page-driven soak
at load ~10: the GIL shared with the HTTP server, the pollers, the live views), against 22 s offline on the same
machine; and the next recording had to wait for it.  In a child it has a process (and a GIL) of its own, runs
:data:`PRODUCTS_NICE` steps below the station's priority so that a recording started meanwhile keeps the CPU it
needs, and dies with the thread that started it (``PR_SET_PDEATHSIG``: a station killed with -9 leaves no
reconstruction behind; the restart makes the products again, :mod:`tankside.server.archive_access`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from tankside.drivers.sim_board import die_with_parent
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
from tankside.sessions.errors import RecordingError
from tankside.sessions.reconstruct.run_products import recon_to_json

#: how many nice steps below the station the products' process runs: +5, a third of the CPU share of each busy
#: thread of the station's when the CPUs are saturated (CFS weights 335 against 1024), all of a core left idle.
PRODUCTS_NICE = 5


def _child() -> None:
    die_with_parent()
    os.nice(PRODUCTS_NICE)


def products_in_child(run_dir: Path, recon: ReconstructionConfig, reference: Path | None = None) -> dict[str, str]:
    """Make ``run_dir``'s products in a child process at lower priority; returns ``{name: file}`` as
    :func:`tankside.sessions.reconstruct.reprocess.process_run_dir` does, or raises :class:`RecordingError`
    with the child's reason (its exit status and last line when it died).  ``reference``: the reference run's
    ``PRODUCTS.nc``, for the child to draw the run's RAO map too."""
    cmd = [sys.executable, "-m", "tankside.sessions.reconstruct.run_products", str(run_dir), "--recon"]
    proc = subprocess.run(
        [*cmd, recon_to_json(recon), *(["--reference", str(reference)] if reference is not None else [])],
        capture_output=True,
        text=True,
        preexec_fn=_child,  # only prctl and nice between fork and exec
        check=False,
    )
    lines = proc.stdout.strip().splitlines()
    try:
        answer = json.loads(lines[-1]) if lines else {}
    except ValueError:
        answer = {}
    if proc.returncode == 0 and isinstance(answer.get("products"), dict):
        return {str(k): str(v) for k, v in answer["products"].items()}
    why = answer.get("error") or (proc.stderr.strip().splitlines() or [""])[-1]
    raise RecordingError(f"the products' process ended with exit status {proc.returncode}: {why}")
