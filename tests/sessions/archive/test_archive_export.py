"""Exports of a recorded run: NetCDF, CSV, PNG and a Rerun .rrd verified by the rerun CLI."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from rec_helpers import run_cli, sim_wavemaker, write_plan
from tankside.sessions.archive.index import Archive
from tankside.sessions.recording.runner import SimRunRequest, record_run
from tankside.sessions.recording.sequence import RecordSettings

RERUN = str(Path(sys.executable).parent / "rerun")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    data = tmp_path_factory.mktemp("data")
    plan = write_plan(data / "PLAN.csv")
    a = Archive(data)
    with sim_wavemaker() as devices:
        row = record_run(a, SimRunRequest("S", plan, RecordSettings(duration_s=1.2)), devices)
    a.close()
    assert row.state == "complete", row.reason
    return data, row.id


def test_netcdf(recorded: tuple[Path, int], tmp_path: Path) -> None:
    data, rid = recorded
    out = tmp_path / "run.nc"
    run_cli("runs", "export", str(rid), "--format", "netcdf", "--out", str(out), "--data-dir", str(data))
    with xr.open_dataset(out) as ds:
        assert ds["z"].shape == (120, 9, 14) and ds["z"].attrs["units"] == "mm"
        assert ds["eta_probe"].shape[1] == 3 and ds["eta_probe"].attrs["units"] == "mm"
        assert ds.attrs["run_state"] == "complete" and ds.attrs["run_id"] == rid
        assert 1.1 < float(ds["probe_time"][-1]) < 1.2


def test_csv_and_png(recorded: tuple[Path, int], tmp_path: Path) -> None:
    data, rid = recorded
    run_cli("runs", "export", str(rid), "--format", "csv", "--out", str(tmp_path / "r.csv"), "--data-dir", str(data))
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[1] == "t_s,eta_centre_mm,eta_mean_mm,n_measured,probe0_mm,probe1_mm,probe2_mm"
    body = np.loadtxt(tmp_path / "r.csv", delimiter=",", skiprows=2)
    assert body.shape == (120, 7) and np.all(body[:, 3] > 100)
    run_cli("runs", "export", str(rid), "--format", "png", "--out", str(tmp_path / "r.png"), "--data-dir", str(data))
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rrd_has_every_stream_on_one_timeline(recorded: tuple[Path, int], tmp_path: Path) -> None:
    data, rid = recorded
    out = tmp_path / "run.rrd"
    run_cli("runs", "export", str(rid), "--format", "rrd", "--out", str(out), "--data-dir", str(data))
    env = {**os.environ, "CI": "true"}  # the rerun CLI sends no analytics on CI
    ok = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True, env=env, timeout=60)
    assert ok.returncode == 0, ok.stderr
    shown = subprocess.run([RERUN, "rrd", "print", str(out)], capture_output=True, text=True, env=env, timeout=60)
    for path in (
        "/tank/cam0/image",
        "/tank/cam1/dots",
        "/world/surface",
        "/series/probe/probe0",
        "/series/elevation/centre",
    ):
        assert path in shown.stdout, path


def test_bad_format_and_unknown_run(recorded: tuple[Path, int], tmp_path: Path) -> None:
    data, rid = recorded
    p = run_cli(
        "runs",
        "export",
        str(rid),
        "--format",
        "mat",
        "--out",
        str(tmp_path / "x"),
        "--data-dir",
        str(data),
        check=False,
    )
    assert p.returncode == 2 and "'mat' is not one of netcdf, csv, png, rrd" in p.stderr
    p = run_cli(
        "runs", "export", "999", "--format", "csv", "--out", str(tmp_path / "x"), "--data-dir", str(data), check=False
    )
    assert p.returncode == 2 and "no run with id 999" in p.stderr
    assert not (tmp_path / "x").exists()


def test_concurrent_exports_of_one_run_use_distinct_temporary_names(recorded: tuple[Path, int], tmp_path: Path) -> None:
    """Four request threads export the same run to the same file at once (the Review page, twice, and two
    supervisors): each writes its own temporary file, every one succeeds, the file is whole."""
    import threading

    from tankside.sessions.archive.export import export

    data, rid = recorded
    a = Archive(data)
    out = tmp_path / "same.nc"
    errors: list[str] = []

    def one(fmt: str) -> None:
        try:
            export(a, rid, fmt, out if fmt == "netcdf" else tmp_path / f"same.{fmt}")
        except Exception as exc:  # collected: every export must succeed
            errors.append(repr(exc))

    threads = [threading.Thread(target=one, args=(f,)) for f in ("netcdf", "netcdf", "netcdf", "png", "png")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    a.close()
    assert errors == []
    with xr.open_dataset(out) as ds:
        assert ds["z"].shape == (120, 9, 14)
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # no temporary left behind


def test_an_export_is_made_once_per_version_of_the_run(recorded: tuple[Path, int], tmp_path: Path) -> None:
    """Twenty readers exporting one run during a recording each wrote the whole file again (a soak's station
    stopped answering): the export is made once, then served as it is until the run's files or record change."""
    import threading

    from tankside.sessions.archive import export as ex

    data, rid = recorded
    a = Archive(data)
    out = tmp_path / "cached.nc"
    made: list[Path] = []
    real = ex.export

    def counting(*args: object, **kw: object) -> Path:
        made.append(Path(str(args[3])))
        return real(*args, **kw)  # type: ignore[arg-type]

    ex.export = counting  # type: ignore[assignment]
    try:
        threads = [threading.Thread(target=ex.export_cached, args=(a, rid, "netcdf", out)) for _ in range(5)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(made) == 1 and out.exists()
        first = out.stat().st_mtime_ns
        assert ex.export_cached(a, rid, "netcdf", out) == out and len(made) == 1 and out.stat().st_mtime_ns == first
        a.update_run(rid, reason="re-checked by the operator")  # the record is in the file's attributes
        ex.export_cached(a, rid, "netcdf", out)
        assert len(made) == 2
    finally:
        ex.export = real  # type: ignore[assignment]
        a.close()


def test_series_are_read_once_per_version_and_read_only(recorded: tuple[Path, int]) -> None:
    from tankside.sessions.archive.export import load_series

    data, rid = recorded
    a = Archive(data)
    d = a.run_dir(a.get_run(rid))
    a.close()
    s1, s2 = load_series(d), load_series(d)
    assert s1 is s2 and s1["z"].shape == (120, 9, 14)
    with pytest.raises(ValueError, match="read-only"):
        s1["eta_centre"][0] = 0.0
