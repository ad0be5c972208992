"""Campaigns edited and redone from the Record page (issue 15 item 2): an aborted reference is planned again
(the old run kept, the structure runs pointed at the new one); a campaign is renamed; supervisors change nothing."""

from __future__ import annotations

from collections.abc import Callable

from fastapi.testclient import TestClient
from tankside.server.archive_access import open_archive


def test_an_aborted_reference_is_redone_and_the_campaign_renamed(as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    matrix = {"wave": {"frequency_hz": [1.7]}, "structure": {"structure": ["A"]}}
    made = tech.post("/api/campaigns", json={"session": "C", "name": "pair", "matrix": matrix})
    assert made.status_code == 201, made.text
    cid = made.json()["id"]
    items = {it["role"]: it for it in made.json()["items"]}
    ref, struct = items["reference"]["run_id"], items["structure"]["run_id"]
    assert items["structure"]["reference_run_id"] == ref
    assert tech.post(f"/api/campaigns/{cid}/runs/{struct}/redo").status_code == 409  # still planned: nothing to redo
    a = open_archive(tech.app, tech.app.state.station)  # type: ignore[attr-defined]
    a.update_run(ref, state="aborted", reason="stopped by technician")  # the reference went wrong
    assert sup.post(f"/api/campaigns/{cid}/runs/{ref}/redo").status_code == 403
    assert tech.post(f"/api/campaigns/{cid}/runs/999/redo").status_code == 404
    r = tech.post(f"/api/campaigns/{cid}/runs/{ref}/redo")
    assert r.status_code == 201, r.text
    new = r.json()["redo_run_id"]
    got = {it["run_id"]: it for it in r.json()["items"]}
    assert got[ref]["state"] == "aborted" and got[ref]["redone"] is True  # the old run is kept as it was
    assert got[new]["state"] == "planned" and got[new]["role"] == "reference" and got[new]["index"] == got[ref]["index"]
    assert got[struct]["reference_run_id"] == new  # the structure's RAO will be taken against the redone reference
    assert tech.post(f"/api/campaigns/{cid}/runs/{ref}/redo").status_code == 201  # may be redone again (a new row)
    renamed = tech.patch(f"/api/campaigns/{cid}", json={"name": "pair at 1.7 Hz"})
    assert renamed.status_code == 200 and renamed.json()["name"] == "pair at 1.7 Hz", renamed.text
    assert a.get_run(new).tags == ["campaign:pair at 1.7 Hz"]
    assert sup.patch(f"/api/campaigns/{cid}", json={"name": "x"}).status_code == 403
    assert tech.patch("/api/campaigns/9999", json={"name": "x"}).status_code == 404
