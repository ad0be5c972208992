"""The ``tankside`` console command.

Each feature's commands live in their own module under ``tankside.server.commands``; a module exposes
``register(app)`` and is listed in :data:`COMMAND_MODULES`.  The modules import only typer (and numpy) at the
top: every heavy import (scipy, xarray, OpenCV, numba, FastAPI, matplotlib) is inside the command that needs it,
so ``tankside --help`` and every command's start-up stay well under a second.
"""

from __future__ import annotations

import typer

from .commands import (
    analysis,
    bench,
    calibrate,
    cameras,
    demo,
    devices,
    firmware,
    probe,
    reconstruct,
    runs,
    sim,
    station,
    wavemaker,
    wec,
    wec_rao,
    wec_sea,
)

#: Modules that add commands to the ``tankside`` app (one per feature; ``wec_rao`` and ``wec_sea`` join the
#: ``wec`` group, so they come after :mod:`.commands.wec`).
COMMAND_MODULES = (
    wavemaker,
    probe,
    devices,
    reconstruct,
    calibrate,
    bench,
    demo,
    station,
    analysis,
    cameras,
    wec,
    wec_rao,
    wec_sea,
    runs,
    firmware,
    sim,
)

app = typer.Typer(
    name="tankside",
    help="Tankside: stereo-vision water-wave measurement station.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"tankside {version('tankside')}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Tankside: stereo-vision water-wave measurement station."""


def build_app() -> typer.Typer:
    """Return the app with every feature's commands registered (idempotent)."""
    if not getattr(app, "_tankside_registered", False):
        for module in COMMAND_MODULES:
            module.register(app)
        app._tankside_registered = True  # type: ignore[attr-defined]
    return app


def main() -> None:
    """Console-script entry point."""
    build_app()()


if __name__ == "__main__":
    main()
