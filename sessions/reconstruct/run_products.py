"""One recorded run's products in a process of its own: ``python -m tankside.sessions.reconstruct.run_products
RUN_DIR [--recon JSON] [--reference PRODUCTS.nc]``.

The station makes a run's products (surface, probes, analysis: :func:`.reprocess.process_run_dir`) in such a
process at a lower CPU priority than itself, so the reconstruction of a 60 s run neither shares the station's GIL
with its HTTP server, live views and board link, nor keeps the next recording from starting.  The child is the
products' one writer (each file written atomically, the manifest last); the station reads them only once the
child has answered.

It also draws the run's Review maps into its ``maps/`` cache (:func:`~tankside.sessions.products.review_maps.
premake_maps`), so their first view is a file read.
Prints one JSON line on standard output: ``{"products": {name: file}, "maps": [kind, ...]}`` (exit 0), or
``{"error": message}`` (exit 2) when the run cannot be reconstructed as asked (no complete frames, disk full, a
broken raw store).
``--recon`` is :func:`recon_to_json` of the :class:`~tankside.pipeline.stereo.reconstruction.ReconstructionConfig`
(default: the run.json grid with default settings).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from tankside.pipeline.errors import PipelineError
from tankside.pipeline.stereo.detection import DetectorConfig
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
from tankside.sessions.errors import RecordingError, SessionsError


def recon_to_json(recon: ReconstructionConfig) -> str:
    """``recon`` as a JSON object (the detector's settings nested under ``detector``)."""
    return json.dumps(asdict(recon))


def recon_from_json(text: str) -> ReconstructionConfig:
    """The inverse of :func:`recon_to_json`; an unknown key raises ``ValueError`` naming it."""
    d: dict[str, Any] = json.loads(text)
    det: dict[str, Any] = dict(d.pop("detector", {}))
    for cls, values in ((ReconstructionConfig, d), (DetectorConfig, det)):
        unknown = set(values) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"{cls.__name__} has no setting {sorted(unknown)[0]!r}")
    if isinstance(det.get("flux_range"), list):
        det["flux_range"] = tuple(det["flux_range"])
    return ReconstructionConfig(**d, detector=DetectorConfig(**det))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tankside.sessions.reconstruct.run_products")
    ap.add_argument("run_dir")
    ap.add_argument("--recon", default=None, help="ReconstructionConfig as JSON (recon_to_json)")
    ap.add_argument("--reference", default=None, help="the reference run's PRODUCTS.nc (its RAO map is drawn too)")
    args = ap.parse_args(argv)
    from tankside.sessions.reconstruct.reprocess import process_run_dir

    try:
        recon = recon_from_json(args.recon) if args.recon else None
        products = process_run_dir(args.run_dir, recon, force=True)
    except (OSError, RuntimeError, ValueError, PipelineError, RecordingError, SessionsError) as exc:
        print(json.dumps({"error": f"{type(exc).__name__}: {exc}"}), flush=True)  # RuntimeError: netCDF, disk full
        return 2
    from tankside.sessions.products.review_maps import premake_maps

    ref = Path(args.reference) if args.reference else None
    run_dir = Path(args.run_dir)
    maps = premake_maps(run_dir, run_dir / products["analysis"], ref) if "analysis" in products else []
    print(json.dumps({"products": products, "maps": maps}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
