"""Every ``tankside`` subcommand answers ``--help``."""

from __future__ import annotations

import typer
from tankside.server.cli import build_app
from typer.testing import CliRunner


def _paths(cmd: object, prefix: list[str]) -> list[list[str]]:
    out = [prefix]
    subs = getattr(cmd, "commands", None)  # groups (Typer apps) hold their subcommands here
    if subs:
        for name, sub in subs.items():
            out += _paths(sub, [*prefix, name])
    return out


def test_every_subcommand_has_help():
    app = build_app()
    root = typer.main.get_command(app)
    paths = _paths(root, [])
    names = {" ".join(p) for p in paths}
    assert {"reconstruct", "bench reconstruct", "calibrate dlt", "calibrate stereo"} <= names
    runner = CliRunner()
    for p in paths:
        res = runner.invoke(app, [*p, "--help"])
        assert res.exit_code == 0, (p, res.output)
        assert "Usage" in res.output
