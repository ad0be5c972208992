"""``tankside wec sea-states``: Table 4.1 — full-scale sea states at model scale, and their wavemaker plans.

The plans come from the wavemaker's own JONSWAP generator (:func:`tankside.pipeline.wavemaker.request.make_trajectory`,
the analysis issue's spectrum) and are checked against the rig's limits; every plan is made before any is written, so a
refused sea state leaves the folder as it was.  Hangs on the ``wec`` group of :mod:`.wec`.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ...pipeline.errors import PipelineError
from ...sessions.errors import SessionsError
from .common import data_dir, fail
from .wec import wec_app


def register(app: typer.Typer) -> None:
    """The command is added to the ``wec`` group (registered by :mod:`.wec`)."""
    wec_app.command("sea-states")(sea_states)


def sea_states(
    state: list[str] = typer.Option(..., "--state", help="Full-scale sea state HS,TP (m, s); repeat per state."),
    scale: float = typer.Option(10.0, "--scale", help="Froude scale factor λ (10 for a 1:10 model)."),
    plans: Path | None = typer.Option(None, "--plans", help="Folder to write one JONSWAP PLAN.csv per sea state."),
    duration: float = typer.Option(64.0, "--duration", help="Model-scale duration of each plan, s."),
    gamma: float = typer.Option(3.3, "--gamma", help="JONSWAP peak enhancement."),
    seed: int = typer.Option(1, "--seed", help="Random-phase seed (the same for every state)."),
    data: str = typer.Option(None, "--data-dir", help="Station data folder (its measured transfer table)."),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Model-scale Hs = H/λ and Tp = T/√λ of each full-scale sea state; optionally their wavemaker plans."""
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker.request import load_transfer, make_trajectory
    from tankside.pipeline.wavemaker.rig import WavemakerRig
    from tankside.sessions.wec.power import parse_sea_state, sea_state_rows

    try:
        rows = sea_state_rows([parse_sea_state(s) for s in state], scale)
    except SessionsError as exc:
        raise fail(str(exc)) from None
    if plans is not None:
        if not plans.is_dir():
            raise fail(f"--plans {plans}: folder does not exist")
        if not 0 < duration <= 3600:
            raise fail(f"--duration {duration:g} s must be in (0, 3600] s")
        rig = WavemakerRig.from_toml(None)
        table = load_transfer(data_dir(data))
        made = []
        for k, r in enumerate(rows, 1):
            try:
                traj, params = make_trajectory(
                    "jonswap",
                    rig,
                    table,
                    hs=r["hs_model_m"] * 1000.0,
                    tp=r["tp_model_s"],
                    gamma=gamma,
                    duration=duration,
                    seed=seed,
                )
                made.append(ss.plan(traj, rig, waveform_params=params))
            except PipelineError as exc:
                raise fail(
                    f"sea state {k} (Hs {r['hs_full_m']:g} m, Tp {r['tp_full_s']:g} s full scale; "
                    f"{r['hs_model_m'] * 1000:.4g} mm, {r['tp_model_s']:.4g} s model): {exc}"
                ) from None
        for k, (r, plan) in enumerate(zip(rows, made, strict=True), 1):
            r["plan"] = str(plans / f"seastate_{k:02d}.csv")
            plan.write_csv(Path(r["plan"]))
    if as_json:
        typer.echo(json.dumps({"scale": scale, "sea_states": rows}))
        return
    typer.echo(f"{'':<8}" + "".join(f"{k:>9}" for k in range(1, len(rows) + 1)))
    for key, label in (
        ("hs_model_m", "H_m (m)"),
        ("hs_full_m", "H_f (m)"),
        ("tp_model_s", "T_m (s)"),
        ("tp_full_s", "T_f (s)"),
    ):
        typer.echo(f"{label:<8}" + "".join(f"{r[key]:>9.3f}" for r in rows))
    for r in rows:
        if "plan" in r:
            typer.echo(f"wrote {r['plan']}")
