"""A waveform request → the plunger trajectory: the one definition the CLI, the Wavemaker page and the sea-state
tables use (``tankside wavemaker plan``, ``POST /api/wavemaker/plan``, ``tankside wec sea-states``).

Messages name the quantity and its unit ("regular needs frequency (Hz)"); a refusal also lists the request fields
it is about (:attr:`RequestError.fields`, the keyword names below) so each surface can point at its own input
(a CLI option, a page field) without rewriting the text.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NoReturn

from tankside.pipeline.errors import WaveformError
from tankside.pipeline.wavemaker import plunger_transfer as pt
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig

WAVE_TYPES = ("regular", "stokes", "solitary", "jonswap", "csv")


class RequestError(WaveformError):
    """A waveform request with missing or contradictory quantities; ``fields`` names them (keyword names of
    :func:`make_trajectory`: ``freq``, ``amp``, ``wave_height``, ``hs``, ``tp``, ``duration``, ``csv_path``,
    ``transfer``, ``wave_type``)."""

    def __init__(self, message: str, *fields: str) -> None:
        super().__init__(message)
        self.fields = fields


def transfer_path(data_dir: Path) -> Path:
    """Where a data directory keeps the measured H/S transfer table."""
    return data_dir / "wavemaker" / "transfer.json"


def load_transfer(data_dir: Path) -> pt.TransferTable:
    """The measured H/S transfer table of ``data_dir`` (``wavemaker/transfer.json``), or the default one."""
    path = transfer_path(data_dir)
    return pt.TransferTable.load(path) if path.exists() else pt.TransferTable()


def make_trajectory(
    wave_type: str,
    rig: WavemakerRig,
    table: pt.TransferTable,
    *,
    freq: float | None = None,
    amp: float | None = None,
    wave_height: float | None = None,
    cycles: int = 3,
    ramp: int = 0,
    hs: float | None = None,
    tp: float | None = None,
    gamma: float = 3.3,
    duration: float | None = None,
    seed: int = 1,
    csv_path: Path | None = None,
    transfer: str = "table",
) -> tuple[wf.Trajectory, dict[str, Any] | None]:
    """The plunger trajectory of one waveform request: ``freq`` Hz, ``amp`` (plunger) mm, ``wave_height`` mm via
    the transfer (``"table"``: measured H/S, ``"theory"``: eq. 2.17), ``hs`` mm, ``tp`` s, ``duration`` s.

    Returns the trajectory and the parameters to record in the PLAN.csv header (None: the trajectory's own).
    Missing or contradictory quantities raise :class:`RequestError` naming them.
    """

    def need(msg: str, *fields: str) -> NoReturn:
        raise RequestError(msg, *fields)

    def height_per_stroke(f: float, h_mm: float) -> float:
        if transfer == "theory":
            s = pt.theory_stroke_mm(h_mm, f, rig.depth_mm, rig.wedge_angle_deg, rig.waterline_width_mm)
            if not (s > 0 and math.isfinite(h_mm / s)):
                need(
                    f"wave height {h_mm:g} mm at {f:g} Hz: the theory transfer (eq. 2.17) gives no usable "
                    f"plunger stroke ({s:g} mm); use a larger height or the measured transfer table",
                    "wave_height",
                    "transfer",
                )
            return h_mm / s
        if transfer != "table":
            need(f"transfer {transfer!r}: choose table or theory", "transfer")
        return float(table.ratio(f, rig.depth_mm))

    params: dict[str, Any] = {}
    if wave_type in ("regular", "stokes") and freq is None:
        need(f"{wave_type} needs frequency (Hz)", "freq")
    if wave_type == "regular":
        assert freq is not None
        if (amp is None) == (wave_height is None):
            need("regular needs exactly one of plunger amplitude (mm) or wave height (mm)", "amp", "wave_height")
        if amp is not None:
            a = amp
        else:
            assert wave_height is not None
            a = wave_height / height_per_stroke(freq, wave_height) / 2
        traj = wf.regular(freq, a, cycles, ramp)
        params = dict(traj.params)
        if wave_height is not None:
            params.update(wave_height_mm=wave_height, transfer=transfer)
    elif wave_type == "stokes":
        assert freq is not None
        if wave_height is None:
            need("stokes needs wave height (mm)", "wave_height")
        traj = wf.stokes(freq, wave_height, rig.depth_mm, cycles, ramp, height_per_stroke(freq, wave_height))
    elif wave_type == "solitary":
        if wave_height is None:
            need("solitary needs wave height (mm)", "wave_height")
        traj = wf.solitary(wave_height, rig.depth_mm, rig.wedge_angle_deg, rig.waterline_width_mm)
    elif wave_type == "jonswap":
        if hs is None or tp is None or duration is None:
            need("jonswap needs Hs (mm), Tp (s) and duration (s)", "hs", "tp", "duration")
        if transfer == "theory":
            need("jonswap uses the measured transfer table, not the theory transfer", "transfer")
        traj = wf.jonswap(hs, tp, duration, seed, table, rig.depth_mm, gamma, f_max_hz=rig.max_frequency_hz)
    elif wave_type == "csv":
        if csv_path is None:
            need("csv needs a custom series (columns t_s,x_mm)", "csv_path")
        traj = wf.from_csv(csv_path)
    else:
        need(f"waveform type {wave_type!r}: choose {', '.join(WAVE_TYPES[:-1])} or {WAVE_TYPES[-1]}", "wave_type")
    return traj, params or None
