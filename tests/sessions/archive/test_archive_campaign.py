"""Campaigns: test matrix → ordered checklist, structure runs paired with their no-structure reference."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from tankside.sessions.archive.campaign import Matrix, checklist, create_campaign, progress
from tankside.sessions.archive.index import Archive
from tankside.sessions.errors import ArchiveError


def thesis_matrix(repeats: int = 1) -> Matrix:
    return Matrix(
        wave={"frequency_hz": [1.0, 1.5, 2.0, 2.5, 3.0, 3.5], "amplitude_mm": [1.0, 2.0]},
        structure={"shape": ["cyl", "cube", "cone", "wedge", "sphere"], "orientation_deg": [0, 90]},
        setup={"depth_mm": [100, 200, 300]},
        repeats=repeats,
    )


def test_thesis_sized_checklist_order_and_pairs() -> None:
    items = checklist(thesis_matrix(repeats=2))
    assert len(items) == (3 * 12 * (1 + 10)) * 2 == thesis_matrix(2).count()
    depths = [it["factors"]["depth_mm"] for it in items]
    assert depths == sorted(depths)  # depth changes only twice
    first_depth = items[: len(items) // 3]
    roles = [it["role"] for it in first_depth]
    assert roles[:24] == ["reference"] * 24 and set(roles[24:]) == {"structure"}
    shapes = [it["factors"]["shape"] for it in first_depth[24:]]
    changes = sum(a != b for a, b in itertools.pairwise(shapes))
    assert changes == 4  # the model is swapped once per shape (orientation inside)


def test_campaign_runs_link_to_their_reference(tmp_path: Path) -> None:
    a = Archive(tmp_path)
    cid = create_campaign(a, "Ch3", "shapes", thesis_matrix())
    p = progress(a, cid)
    assert p["total"] == 396 and p["by_state"] == {"planned": 396} and p["next"]["index"] == 0
    by_id = {it["run_id"]: it for it in p["items"]}
    structure = [it for it in p["items"] if it["role"] == "structure"]
    assert len(structure) == 360
    for it in structure:
        ref = by_id[it["reference_run_id"]]
        assert ref["role"] == "reference" and ref["factors"]["shape"] == "none"
        for k in ("depth_mm", "frequency_hz", "amplitude_mm"):
            assert ref["factors"][k] == it["factors"][k]
    a.update_run(p["items"][0]["run_id"], state="complete")
    p2 = progress(a, cid)
    assert p2["done"] == 1 and p2["next"]["index"] == 1
    a.close()


@pytest.mark.parametrize(
    ("bad", "msg"),
    [
        ({"wave": {}}, "at least one wave factor"),
        ({"wave": {"f": []}}, "non-empty list"),
        ({"wave": {"f": [1]}, "repeats": 0}, "repeats 0 must be within 1-100"),
        ({"wave": {"f": [1]}, "setup": {"f": [2]}}, "repeat across groups"),
        ({"wave": {"f": [1]}, "speed": 3}, "unknown keys"),
        ({"wave": {"f": list(range(300))}, "structure": {"s": list(range(100))}}, "exceeds the limit of 20000"),
    ],
)
def test_bad_matrix(bad: dict, msg: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ArchiveError, match=msg):
        Matrix.from_dict(bad)
