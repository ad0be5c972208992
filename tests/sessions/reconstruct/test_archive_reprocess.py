"""Reprocessing with Dask distributed: a local cluster, idempotent, resumable, --force."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from rec_helpers import run_cli, write_plan
from tankside.sessions.archive.index import Archive
from tankside.sessions.recording.runner import SimRunRequest, record_run
from tankside.sessions.recording.sequence import RecordSettings


@pytest.fixture(scope="module")
def session_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data = tmp_path_factory.mktemp("data")
    plan = write_plan(data / "PLAN.csv")
    a = Archive(data)
    for _ in range(2):
        req = SimRunRequest("R", plan, RecordSettings(duration_s=0.8, preroll_s=0.2), wavemaker=False)
        record_run(a, req)
    a.close()
    return data


def test_reprocess_is_idempotent_resumable_and_forceable(session_data: Path) -> None:
    d = str(session_data)
    a = Archive(session_data)
    dirs = [a.run_dir(r) for r, _ in a.runs("R")]
    a.close()
    for rd in dirs:  # as if a new method version came out: nothing is current
        (rd / "products.json").unlink()
        (rd / "surface.nc").unlink()
    first = json.loads(run_cli("reprocess", "--session", "R", "--workers", "1", "--json", "--data-dir", d).stdout)
    assert (first["runs"], first["processed"], first["skipped"]) == (2, 2, 0)
    assert all((rd / "surface.nc").exists() for rd in dirs)
    (dirs[1] / "products.json").unlink()  # a run a crashed reprocess never finished
    resumed = json.loads(run_cli("reprocess", "--session", "R", "--workers", "1", "--json", "--data-dir", d).stdout)
    assert (resumed["processed"], resumed["skipped"]) == (1, 1)
    forced = json.loads(
        run_cli("reprocess", "--session", "R", "--workers", "2", "--force", "--json", "--data-dir", d).stdout
    )
    assert forced["processed"] == 2
    status = json.loads((session_data / "reprocess_status.json").read_text())
    assert status["done"] == status["total"] == 2
    a = Archive(session_data)
    assert all("surface" in r.products for r, _ in a.runs("R"))
    a.close()


def test_unknown_session_and_scheduler(session_data: Path) -> None:
    p = run_cli("reprocess", "--session", "nope", "--data-dir", str(session_data), check=False)
    assert p.returncode == 2 and "no session named 'nope'" in p.stderr
    p = run_cli(
        "reprocess",
        "--session",
        "R",
        "--scheduler",
        "tcp://127.0.0.1:1",
        "--connect-timeout",
        "1",
        "--data-dir",
        str(session_data),
        check=False,
    )
    assert p.returncode == 2 and "tcp://127.0.0.1:1" in p.stderr
