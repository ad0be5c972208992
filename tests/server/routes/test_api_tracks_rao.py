"""``GET /api/runs/{id}/tracks/rao`` on a regular-wave float run recorded through the simulated rig (no plan: the
wave frequency comes from the front probe) and tracked through the API; refusals in words."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from station_helpers import signed_in
from tankside.server.archive_access import open_archive
from tankside.sessions.recording.sim_rig import SimRigSpec
from track_helpers import recorded_body_run, station_app, track_through_api


def test_rao_of_a_tracked_regular_run(tmp_path_factory: pytest.TempPathFactory) -> None:
    app = station_app(tmp_path_factory.mktemp("rao") / "data")
    with TestClient(app) as anon:
        a = open_archive(app, app.state.station)
        rid = recorded_body_run(a, "regular", seconds=5.0, fps=50.0, preroll_s=0.5)
        sup = signed_in(app, "supervisor")
        assert sup.get(f"/api/runs/{rid}/tracks/rao").status_code == 404  # not tracked yet
        track_through_api(signed_in(app, "technician"), rid)
        assert anon.get(f"/api/runs/{rid}/tracks/rao").status_code == 401
        r = sup.get(f"/api/runs/{rid}/tracks/rao", params={"window": "2:4.9", "max_points": 100})
        assert r.status_code == 200, r.text
        d = r.json()
        spec = SimRigSpec()
        true_rao = SimRigSpec.BODY_RAO_DEG_PER_MM * 1000.0
        print(f"\nRAO {d['rao']:.1f} deg/m (true {true_rao:g}) at {d['freq_hz']:.4f} Hz from the {d['frequency_from']}")
        assert d["frequency_from"] == "probe" and d["freq_hz"] == pytest.approx(spec.freq_hz, abs=0.005)
        assert d["wave_amplitude_mm"] == pytest.approx(spec.amplitude_mm, rel=0.02)
        assert d["rao"] == pytest.approx(true_rao, rel=0.01) and d["rao_unit"] == "deg/m"
        assert len(d["motion"]["t_s"]) <= 100 and len(d["probe"]["eta_mm"]) <= 100
        fixed = sup.get(f"/api/runs/{rid}/tracks/rao", params={"window": "2:4.9", "freq_hz": 2.0}).json()
        assert fixed["frequency_from"] == "given" and fixed["rao"] == pytest.approx(d["rao"], rel=0.01)
        for params, words in (
            ({"quantity": "heave"}, "quantity 'heave'"),
            ({"freq_hz": -1}, "-1.0 Hz must be"),
            ({"window": "4:1"}, "t0 < t1"),
            ({"probe": "nope"}, "no probe 'nope'"),
            ({"zero": "middle"}, "angle zero 'middle'"),
        ):
            bad = sup.get(f"/api/runs/{rid}/tracks/rao", params=params)
            assert bad.status_code == 422 and words in bad.json()["detail"], (params, bad.text)
