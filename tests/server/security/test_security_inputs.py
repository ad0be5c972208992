"""Issue 16, item 3: bounded inputs.  A deep, NaN or 1e400 body, a long path or a non-finite number in a query is
a 422 naming the field, nothing is stored, and the archive keeps answering.  Through uvicorn (a 500 there also
reset the keep-alive connection)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from security_helpers import live_station, session_as

MAX_JSON_DEPTH = 32  # tankside.server.security.input_limits.MAX_JSON_DEPTH (checked below)


def _deep(n: int) -> dict[str, object]:
    root: dict[str, object] = {}
    cur = root
    for _ in range(n):
        nxt: dict[str, object] = {}
        cur["a"] = nxt
        cur = nxt
    return root


def test_deep_nan_and_overflowing_bodies_are_422_and_the_archive_still_answers(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        s = session_as(live.base, "technician")
        url = f"{live.base}/api/sessions"
        r = s.post(url, json={"name": "deep", "structure": _deep(300)})
        assert r.status_code == 422, r.text
        d = r.json()["detail"][0]
        assert d["type"] == "json_too_deep" and d["loc"][:3] == ["body", "structure", "a"]
        assert f"at most {MAX_JSON_DEPTH}" in d["msg"]
        for raw, token in (
            ('{"name": "n1", "structure": {"x": NaN}}', "NaN"),
            ('{"name": "n2", "structure": {"x": -Infinity}}', "-Infinity"),
            ('{"name": "n3", "water_depth_mm": 1e400}', "±1.8e308"),
        ):
            r = s.post(url, data=raw, headers={"Content-Type": "application/json"})
            assert r.status_code == 422, (raw, r.text)
            d = r.json()["detail"][0]
            assert d["type"] == "finite_number" and token in d["msg"], d
        assert r.json()["detail"][0]["loc"] == ["body", "water_depth_mm"]
        r = s.post(url, data="[" * 100_000 + "]" * 100_000, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and r.json()["detail"][0]["type"] == "json_too_deep"
        got = s.get(url)
        assert got.status_code == 200, got.text
        assert not {x["name"] for x in got.json()["sessions"]} & {"deep", "n1", "n2", "n3"}
        assert s.post(url, json={"name": "fine", "structure": _deep(5)}).status_code == 201  # ordinary still passes
        assert s.get(url).status_code == 200


def test_long_paths_and_non_finite_query_numbers_are_422(tmp_path: Path) -> None:
    with live_station(tmp_path / "d") as live:
        s = session_as(live.base, "technician")
        for path in ("/api/files/" + "x" * 5000, "/api/runs/" + "9" * 5000, "/api/files/a/" + "b" * 300):
            r = s.get(live.base + path)
            assert r.status_code == 422 and "exceeds the limit" in r.json()["detail"][0]["msg"], (path[:20], r.text)
        r = s.get(f"{live.base}/api/runs/1/tracks/power", params={"damping": "nan"})
        assert r.status_code == 422, r.text
        assert r.json()["detail"][0]["loc"] == ["query", "damping"]
        r = s.get(f"{live.base}/api/runs/1/tracks/power", params={"damping": "1e400"})
        assert r.status_code == 422
        assert s.get(f"{live.base}/api/sessions", params={"session": "nan"}).status_code == 200  # a string may be "nan"
        assert s.get(f"{live.base}/api/health").status_code == 200


@pytest.mark.parametrize("body", [b'{"a": [1, 2.5, "NaN", {"b": 1e308}]}', b"", b"[]", b"not json", b'"x"'])
def test_ordinary_bodies_pass(body: bytes) -> None:
    from tankside.server.security.input_limits import check_json

    check_json(body)


@pytest.mark.parametrize(
    ("body", "loc"),
    [
        (b'{"a": [0, {"b": NaN}]}', ["body", "a", 1, "b"]),
        (b'{"x": ' + b"9" * 400 + b"}", ["body", "x"]),
        (b"Infinity", ["body"]),
        (json.dumps({"m": _deep(MAX_JSON_DEPTH)}).encode(), ["body", "m", *["a"] * 8]),
    ],
)
def test_refused_bodies_name_the_field(body: bytes, loc: list[object]) -> None:
    from tankside.server.security import input_limits
    from tankside.server.security.input_limits import InputRefused, check_json

    assert input_limits.MAX_JSON_DEPTH == MAX_JSON_DEPTH
    with pytest.raises(InputRefused) as e:
        check_json(body)
    assert e.value.detail[0]["loc"] == loc
