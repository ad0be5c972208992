"""``tankside serve`` (the station) and ``tankside user add|list`` (accounts)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from ..config import RigConfig

user_app = typer.Typer(help="Station accounts (technician, supervisor, admin).", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)
    app.add_typer(user_app, name="user")


def _config(config: Path | None, data: Path | None, **station: object) -> RigConfig:
    from ..config import load_config
    from ..errors import ConfigError

    try:
        cfg = load_config(config)
        return cfg.with_station(data_dir=str(data) if data else None, **station)
    except ConfigError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None


def serve(
    config: Path | None = typer.Option(None, "--config", help="Rig configuration TOML (default: simulated rig)."),
    host: str | None = typer.Option(None, "--host", help="Address to bind (default 127.0.0.1)."),
    port: int | None = typer.Option(None, "--port", help="HTTP port (default 8000)."),
    data: Path | None = typer.Option(None, "--data", help="Data directory (database, runs)."),
) -> None:
    """Start the station: web UI at /, API at /api/, 3D view proxied at /viser/."""
    import uvicorn
    from tankside.server.security.accounts import ensure_first_accounts
    from tankside.server.security.client_address import uvicorn_config

    from ...pipeline.errors import PipelineError
    from ..app import create_app

    cfg = _config(config, data, host=host, port=port)
    try:
        app = create_app(cfg)
    except PipelineError as exc:  # e.g. an unreadable calibration file
        typer.echo(f"error: {cfg.source or 'rig config'}: calibration: {exc}", err=True)
        raise typer.Exit(2) from None
    st = app.state.station
    created = ensure_first_accounts(st.db)
    if created:
        typer.echo("First start: created these accounts (passwords are shown only this once):")
        for name, pw in created.items():
            typer.echo(f"    {name:<12} {pw}")
        typer.echo("Add more with `tankside user add NAME --role technician|supervisor|admin`.")
    h = cfg.station.host
    if h not in ("127.0.0.1", "localhost", "::1"):
        typer.echo(f"warning: binding {h}; put a TLS reverse proxy in front (docker/REMOTE.md)", err=True)
    typer.echo(
        f"Tankside station on http://{h}:{cfg.station.port}/  (data: {st.data_dir}, "
        f"{'simulated' if cfg.simulated else 'hardware'} rig)"
    )
    # uvicorn's own X-Forwarded-For handling stays off: the app trusts only [station] trusted_proxies
    uvicorn.Server(uvicorn_config(app, h, cfg.station.port, log_level="info")).run()


@user_app.command("add")
def user_add(
    name: str = typer.Argument(..., help="Account name (letters, digits, . _ -)."),
    role: str = typer.Option(..., "--role", help="technician, supervisor or admin."),
    password_stdin: bool = typer.Option(False, "--password-stdin", help="Read the password from stdin."),
    config: Path | None = typer.Option(None, "--config", help="Rig configuration TOML."),
    data: Path | None = typer.Option(None, "--data", help="Data directory holding the database."),
) -> None:
    """Create an account (prompts for the password twice unless --password-stdin)."""
    from tankside.server.security.accounts import add_user, check_new

    from ..db import Database
    from ..errors import AccountError

    cfg = _config(config, data)
    if password_stdin:
        password = sys.stdin.readline().rstrip("\r\n")
    else:
        password = typer.prompt("Password", hide_input=True, confirmation_prompt=True)
    try:
        check_new(name, role, password)
        db = Database.in_data_dir(cfg.station.data_dir, cfg.station.database_url)
        add_user(db, name, role, password)
        db.close()
    except AccountError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo(f"created {role} {name}")


@user_app.command("list")
def user_list(
    config: Path | None = typer.Option(None, "--config", help="Rig configuration TOML."),
    data: Path | None = typer.Option(None, "--data", help="Data directory holding the database."),
) -> None:
    """List accounts with their roles."""
    from sqlalchemy import select

    from ..db import Database, User

    cfg = _config(config, data)
    db = Database.in_data_dir(cfg.station.data_dir, cfg.station.database_url)
    with db.session() as s:
        for u in s.scalars(select(User).order_by(User.name)):
            typer.echo(f"{u.name:<20} {u.role:<11} {'active' if u.active else 'disabled'}")
    db.close()
