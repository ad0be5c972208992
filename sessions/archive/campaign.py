"""Campaigns: a test matrix → an ordered checklist of runs, each structure run paired with its reference.

A matrix has three groups of factors (each ``{name: [levels…]}``) and a repeat count:

* ``setup`` — changed slowest (e.g. water depth: refilling takes hours), outermost in the order;
* ``structure`` — the model in the tank (shape, orientation): changed once per setup level;
* ``wave`` — the waveform (frequency, amplitude): cycled fastest.

For every setup level the checklist first runs each wave with *no structure* (role ``reference``), then, per
structure combination, each wave (role ``structure``), every item ``repeats`` times.  A structure run's
reference is the first reference run with the same setup and wave levels: that pair gives the RAO
(structure run / reference run).  Thesis chapter 3: 5 shapes × 2 orientations × 3 depths × 6 frequencies ×
2 amplitudes = 360 structure tests plus 36 references per repeat.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select
from tankside.sessions.archive.index import Archive, CampaignRow, RunRow
from tankside.sessions.errors import ArchiveError, NotFoundError

MAX_ITEMS = 20000


@dataclass
class Matrix:
    wave: dict[str, list[Any]]
    structure: dict[str, list[Any]] = field(default_factory=dict)
    setup: dict[str, list[Any]] = field(default_factory=dict)
    repeats: int = 1

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Matrix:
        unknown = set(d) - {"wave", "structure", "setup", "repeats"}
        if unknown:
            raise ArchiveError(f"campaign matrix: unknown keys {sorted(unknown)}")
        m = cls(
            dict(d.get("wave") or {}),
            dict(d.get("structure") or {}),
            dict(d.get("setup") or {}),
            int(d.get("repeats", 1)),
        )
        m.check()
        return m

    def check(self) -> None:
        if not self.wave:
            raise ArchiveError("campaign matrix needs at least one wave factor (e.g. frequency_hz)")
        if not 1 <= self.repeats <= 100:
            raise ArchiveError(f"repeats {self.repeats} must be within 1-100")
        for group in (self.wave, self.structure, self.setup):
            for name, levels in group.items():
                if not isinstance(levels, list) or not levels:
                    raise ArchiveError(f"factor {name!r} needs a non-empty list of levels")
        names = [*self.wave, *self.structure, *self.setup]
        if len(set(names)) != len(names):
            raise ArchiveError(f"factor names repeat across groups: {names}")
        if self.count() > MAX_ITEMS:
            raise ArchiveError(f"campaign of {self.count()} runs exceeds the limit of {MAX_ITEMS} runs")

    def count(self) -> int:
        n = lambda g: len(list(itertools.product(*g.values()))) if g else 1  # noqa: E731
        return n(self.setup) * n(self.wave) * (1 + (n(self.structure) if self.structure else 0)) * self.repeats

    def as_dict(self) -> dict[str, Any]:
        return {"wave": self.wave, "structure": self.structure, "setup": self.setup, "repeats": self.repeats}


def _combos(group: dict[str, list[Any]]) -> list[dict[str, Any]]:
    return [dict(zip(group, values, strict=True)) for values in itertools.product(*group.values())] or [{}]


def checklist(m: Matrix) -> list[dict[str, Any]]:
    """The ordered items: ``index``, ``role``, ``factors``, ``repeat``, ``reference_key``."""
    items: list[dict[str, Any]] = []
    for setup in _combos(m.setup):
        groups = [("reference", {k: "none" for k in m.structure} if m.structure else {})]
        if m.structure:
            groups += [("structure", s) for s in _combos(m.structure)]
        for role, struct in groups:
            for wave in _combos(m.wave):
                for rep in range(m.repeats):
                    key = {**setup, **wave}
                    items.append(
                        {
                            "index": len(items),
                            "role": role if m.structure else "run",
                            "factors": {**setup, **struct, **wave},
                            "repeat": rep + 1,
                            "reference_key": sorted(key.items()),
                        }
                    )
    return items


def create_campaign(archive: Archive, session: str, name: str, matrix: Matrix) -> int:
    """Store the campaign and its checklist as planned runs (structure runs linked to their reference)."""
    sess = archive.get_or_create_session(session)
    items = checklist(matrix)
    with archive.session() as s:
        camp = CampaignRow(session_id=sess.id, name=name, matrix=matrix.as_dict())
        s.add(camp)
        s.flush()
        refs: dict[str, int] = {}
        for it in items:
            run = RunRow(
                session_id=sess.id,
                campaign_id=camp.id,
                campaign_index=it["index"],
                role=it["role"],
                factors=it["factors"],
                state="planned",
                tags=[f"campaign:{name}"],
            )
            s.add(run)
            s.flush()
            run.directory = f"runs/{sess.id:04d}/{run.id:06d}"
            key = repr(it["reference_key"])
            if it["role"] == "reference":
                refs.setdefault(key, run.id)
            elif it["role"] == "structure":
                run.reference_run_id = refs[key]
        return camp.id


def redo_item(archive: Archive, campaign_id: int, run_id: int) -> int:
    """Plan campaign run ``run_id`` again (an aborted reference, a run that went wrong): a new planned run with the
    same place in the checklist, role, factors and reference; the old run stays as recorded (tagged
    ``redone:<new id>``).  Redoing a reference points the campaign's structure runs that named it at the new one.
    Returns the new run's id; a run still planned or recording has nothing to redo (:class:`ArchiveError`)."""
    with archive.session() as s:
        old = s.get(RunRow, run_id)
        if old is None or old.campaign_id != campaign_id:
            raise NotFoundError(f"campaign {campaign_id} has no run {run_id}")
        if old.state in ("planned", "recording"):
            raise ArchiveError(f"run {run_id} is {old.state}: nothing to redo yet")
        new = RunRow(
            session_id=old.session_id,
            campaign_id=campaign_id,
            campaign_index=old.campaign_index,
            role=old.role,
            factors=dict(old.factors or {}),
            state="planned",
            reference_run_id=old.reference_run_id,
            tags=[t for t in (old.tags or []) if not t.startswith("redone:")],
        )
        s.add(new)
        s.flush()
        new.directory = f"runs/{old.session_id:04d}/{new.id:06d}"
        old.tags = [*(old.tags or []), f"redone:{new.id}"]
        if old.role == "reference":
            for r in s.scalars(
                select(RunRow).where(RunRow.campaign_id == campaign_id, RunRow.reference_run_id == run_id)
            ).all():
                r.reference_run_id = new.id
        return int(new.id)


def rename(archive: Archive, campaign_id: int, name: str) -> None:
    """Give the campaign a new name (its runs' ``campaign:<name>`` tags follow)."""
    if not name.strip():
        raise ArchiveError("a campaign needs a name")
    with archive.session() as s:
        camp = s.get(CampaignRow, campaign_id)
        if camp is None:
            raise NotFoundError(f"no campaign with id {campaign_id}")
        was = f"campaign:{camp.name}"
        camp.name = name.strip()
        for r in s.scalars(select(RunRow).where(RunRow.campaign_id == campaign_id)).all():
            r.tags = [f"campaign:{camp.name}" if t == was else t for t in (r.tags or [])]


def progress(archive: Archive, campaign_id: int) -> dict[str, Any]:
    """Counts by state and the next planned item of a campaign."""
    with archive.session() as s:
        camp = s.get(CampaignRow, campaign_id)
        if camp is None:
            raise NotFoundError(f"no campaign with id {campaign_id}")
        runs = s.scalars(select(RunRow).where(RunRow.campaign_id == campaign_id).order_by(RunRow.campaign_index)).all()
        counts: dict[str, int] = {}
        for r in runs:
            counts[r.state] = counts.get(r.state, 0) + 1
        nxt = next((r for r in runs if r.state == "planned"), None)
        redone = {r.id for r in runs if any(t.startswith("redone:") for t in (r.tags or []))}
        return {
            "id": camp.id,
            "name": camp.name,
            "total": len(runs),
            "by_state": counts,
            "done": counts.get("complete", 0),
            "next": None
            if nxt is None
            else {
                "run_id": nxt.id,
                "index": nxt.campaign_index,
                "role": nxt.role,
                "factors": nxt.factors,
                "reference_run_id": nxt.reference_run_id,
            },
            "items": [
                {
                    "run_id": r.id,
                    "index": r.campaign_index,
                    "role": r.role,
                    "state": r.state,
                    "factors": r.factors,
                    "reference_run_id": r.reference_run_id,
                    "redone": r.id in redone,
                }
                for r in runs
            ],
        }
