"""Every run re-applies its session's camera preset: the run's stored camera settings are the preset as read back."""

from __future__ import annotations

from pathlib import Path

import pytest
from tankside.server.record_cameras import sim_driver_source
from tankside.sessions.archive.index import Archive
from tankside.sessions.archive.presets import PRESET_KEYS, camera_preset, preset_from_settings, save_camera_presets
from tankside.sessions.errors import RecordingError
from tankside.sessions.recording.runner import RunDevices, SimRunRequest, record_run
from tankside.sessions.recording.sequence import RecordSettings
from tankside.sessions.recording.sim_rig import SimRigSpec

COMPARED = ("exposure_us", "gain_db", "pixel_format", "focus_mm")  # frame rate: the run's own fps


def _read_back_preset(spec: SimRigSpec, changes: dict[str, dict[str, float]]) -> dict:
    """A preset as the Setup page saves it: values set on the driver cameras, then read back from them."""
    src = sim_driver_source(spec)
    try:
        for c in src.cameras:
            c.configure(**changes[c.name])
        return preset_from_settings({c.name: c.settings().as_dict() for c in src.cameras}, "technician")
    finally:
        src.close()


def _record(a: Archive, session: str) -> dict:
    req = SimRunRequest(session, None, RecordSettings(duration_s=0.2, fps=20.0, preroll_s=0.0), wavemaker=False)
    row = record_run(a, req, RunDevices(cameras=sim_driver_source))
    assert row.state == "complete", row.reason
    return dict(a.get_run(row.id).camera_settings)


def test_each_run_reapplies_the_session_preset(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    spec = SimRigSpec()
    a.get_or_create_session("P")
    first = _read_back_preset(
        spec, {"cam0": {"exposure_us": 2500, "gain_db": 4.5}, "cam1": {"exposure_us": 3100.5, "gain_db": 12.0}}
    )
    best = first["cameras"]["cam0"]["focus_mm"]  # the lens at best focus, as read back
    save_camera_presets(a, "P", first)
    stored = _record(a, "P")
    for n in ("cam0", "cam1"):
        assert {k: stored[n][k] for k in COMPARED} == {k: first["cameras"][n][k] for k in COMPARED}
        assert stored[n]["frame_rate_hz"] == 20.0 and stored[n]["trigger_mode"] == "on"
    second = _read_back_preset(
        spec,
        {
            "cam0": {"exposure_us": 1800, "gain_db": 9.0, "focus_mm": best * 1.05},
            "cam1": {"exposure_us": 4000, "gain_db": 0.0},
        },
    )
    save_camera_presets(a, "P", second)
    stored = _record(a, "P")  # a new run picks up the changed preset, not the previous run's values
    for n in ("cam0", "cam1"):
        assert {k: stored[n][k] for k in COMPARED} == {k: second["cameras"][n][k] for k in COMPARED}
    assert stored["cam0"]["focus_mm"] == pytest.approx(best * 1.05)
    a.close()


def test_a_preset_out_of_bounds_aborts_before_anything_records(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    a.get_or_create_session("Q")
    save_camera_presets(a, "Q", {"cameras": {"cam0": {"gain_db": 40.0}}})
    req = SimRunRequest("Q", None, RecordSettings(duration_s=0.2, fps=20.0, preroll_s=0.0), wavemaker=False)
    with pytest.raises(RecordingError, match="gain_db 40 dB exceeds the maximum 24 dB"):
        record_run(a, req, RunDevices(cameras=sim_driver_source))
    ((run, _),) = a.runs("Q")
    assert run.state == "aborted" and "preset refused" in run.reason and run.frames_recorded == 0
    a.close()


def test_flat_presets_of_older_archives_still_apply() -> None:
    flat = {"exposure_us": 2000.0, "gain_db": 3.0, "cameras": {"cam1": {"gain_db": 6.0}}}
    assert camera_preset(flat, "cam0") == {"exposure_us": 2000.0, "gain_db": 3.0}
    assert camera_preset(flat, "cam1") == {"exposure_us": 2000.0, "gain_db": 6.0}
    assert set(
        preset_from_settings({"c": {k: 1 for k in PRESET_KEYS} | {"roi": [0, 0, 1, 1]}}, "u")["cameras"]["c"]
    ) == set(PRESET_KEYS)
