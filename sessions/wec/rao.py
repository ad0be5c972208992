"""Regular-wave response of a floating body across a frequency sweep and damping configurations (§4.4.3).

One test = a motion trace (pitch in degrees, or a displacement in mm) and the incoming wave from the front
probe (mm).  Its frequency is the plan's or, when not given, the probe's dominant one
(:func:`tankside.pipeline.wec.analysis.dominant_frequency`); both amplitudes come from a harmonic fit at that
frequency over the same window; RAO = motion amplitude / wave amplitude in m (eq. 4.10: deg/m for pitch).
Full scale (Froude, λ): frequency / √λ, wave period × √λ, angles unchanged, lengths × λ, so a deg/m RAO is
divided by λ and a mm/m RAO is unchanged.

A recorded run supplies a test by itself (:func:`run_test`): its ``tracks.nc`` (Review page or
``tankside wec track``), the probe samples in its journal, the plan frequency in run.json and its campaign
factors as the configuration.  A free-decay run is refused, and so is any test whose probe is not a regular
wave at the frequency (the harmonic explains under :data:`MIN_WAVE_SHARE` of its variance).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.errors import WecError
from tankside.pipeline.wec.analysis import dominant_frequency, harmonic_amplitude_share, response_amplitude
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.run_tracks import TRACKS_FILE, run_rig
from tankside.sessions.wec.traces import Trace, from_tracks

MIN_WAVE_SHARE = 0.5  # of the probe's variance the wave harmonic must explain: below it, there is no regular wave


@dataclass
class RaoTest:
    """One regular-wave test: motion and probe traces, plan frequency (Hz, None = from the probe), label."""

    name: str
    motion: Trace
    probe: Trace
    freq_hz: float | None = None
    config: str = ""
    freq_from: str = "plan"  # where freq_hz came from: "plan" (run.json) or "given" (by the user)


def rao_row(test: RaoTest, window: tuple[float, float] | None = None, scale: float = 10.0) -> dict[str, Any]:
    """Amplitudes and RAO of one test, model and full scale (see the module notes)."""
    if test.probe.unit != "mm":
        raise ProductError(f"{test.name}: the wave probe trace is in {test.probe.unit}; it must be in mm")
    if test.motion.unit not in ("deg", "mm"):
        raise ProductError(f"{test.name}: motion in {test.motion.unit}; give an angle in deg or a displacement in mm")
    if not (scale > 0 and np.isfinite(scale)):
        raise ProductError(f"scale factor {scale} must be finite and > 0")
    try:
        f = test.freq_hz if test.freq_hz is not None else dominant_frequency(test.probe.t_s, test.probe.values)
        if not f > 0:
            raise WecError(f"wave frequency {f} Hz must be > 0 Hz")
        motion_amp = response_amplitude(test.motion.t_s, test.motion.values, f, window)
        wave_mm, share = harmonic_amplitude_share(test.probe.t_s, test.probe.values, f, window)
    except WecError as exc:
        raise ProductError(f"{test.name}: {exc}") from None
    if share < MIN_WAVE_SHARE:
        raise ProductError(
            f"{test.name}: probe {test.probe.name} is not a regular wave at {f:.4g} Hz: the harmonic "
            f"fit explains {100 * share:.1f} % of its variance (an RAO needs at least "
            f"{100 * MIN_WAVE_SHARE:.0f} %); is it a free-decay or irregular-wave test, or is the "
            "window before the waves arrive?"
        )
    if not wave_mm > 0:
        raise ProductError(f"{test.name}: incoming wave amplitude {wave_mm:.4g} mm must be > 0 mm")
    rao = motion_amp / (wave_mm / 1000.0)
    unit = f"{test.motion.unit}/m"
    return {
        "test": test.name,
        "config": test.config,
        "quantity": test.motion.name,
        "freq_hz": float(f),
        "frequency_from": test.freq_from if test.freq_hz is not None else "probe",
        "motion_amplitude": float(motion_amp),
        "motion_unit": test.motion.unit,
        "wave_amplitude_mm": float(wave_mm),
        "rao": float(rao),
        "rao_unit": unit,
        "full_scale": {
            "scale": scale,
            "freq_hz": float(f / np.sqrt(scale)),
            "period_s": float(np.sqrt(scale) / f),
            "wave_amplitude_m": float(wave_mm / 1000.0 * scale),
            "rao": float(rao / scale if test.motion.unit == "deg" else rao),
            "rao_unit": unit,
        },
    }


def rao_table(
    tests: list[RaoTest], window: tuple[float, float] | None = None, scale: float = 10.0
) -> list[dict[str, Any]]:
    """:func:`rao_row` of every test, sorted by configuration then frequency (one RAO curve per configuration)."""
    if not tests:
        raise ProductError("no tests given")
    rows = [rao_row(t, window, scale) for t in tests]
    return sorted(rows, key=lambda r: (r["config"], r["freq_hz"]))


def run_test(
    run_dir: str | Path,
    quantity: str | None = None,
    probe: str | None = None,
    name: str = "",
    config: str | None = None,
    zero: str = "first",
) -> RaoTest:
    """The test a recorded run holds (see the module notes); ``probe`` names the front probe (default: first)."""
    from tankside.sessions.archive.journal import probe_table
    from tankside.sessions.wec.tracks_nc import read_tracks

    d = Path(run_dir)
    tracks = d / TRACKS_FILE
    if not tracks.is_file():
        raise ProductError(
            f"{name or d}: no {TRACKS_FILE} yet; track the markers first (Review page, or tankside wec track RUN_ID)"
        )
    names, table = probe_table(d)
    if not names or len(table) < 8:
        raise ProductError(f"{name or d}: the run holds {len(table)} probe samples; the RAO needs the front probe")
    k = 0 if probe is None else (names.index(probe) if probe in names else -1)
    if k < 0:
        raise ProductError(f"{name or d}: no probe {probe!r} (has {names})")
    rig = run_rig(d)
    body = rig.get("body") or {}
    if body.get("motion") == "decay":
        raise ProductError(
            f"{name or d}: a free-decay run (run.json rig.body.motion = decay) has no regular-wave "
            "response; its RAO is meaningless. Use the free-decay analysis (tankside wec decay)"
        )
    freq = rig.get("wave_freq_hz")
    return RaoTest(
        name=name or str(d),
        motion=from_tracks(read_tracks(tracks), quantity, zero=zero),
        probe=Trace(table[:, 0], table[:, 1 + k], "mm", names[k]),
        freq_hz=float(freq) if freq else None,
        config=config or "",
    )
