"""``tankside firmware bench``: how fast a rig-controller build steps (the library is
:mod:`tankside.drivers.firmware_bench`; this is its command line)."""

from __future__ import annotations

import typer

from .common import fail

firmware_app = typer.Typer(help="Rig-controller firmware: step-rate bench of a board build.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(firmware_app, name="firmware")


@firmware_app.command("bench")
def bench_cmd(
    board: str = typer.Option("mega2560", "--board", help="mega2560 (simavr) | pc | cortex-m4 (QEMU)."),
    as_json: bool = typer.Option(False, "--json", help="Print the whole report as JSON."),
) -> None:
    """Play a ramp of step rates on the board image and report the highest rate with every step within
    10 µs of its plan, the lateness there, queue capacity and seconds, flash and RAM.  cortex-m4 runs under
    QEMU, whose clock counts instructions (not cycle-accurate: the note says so)."""
    from ...drivers.firmware_bench import BenchError, bench

    try:
        report = bench(board)
    except BenchError as exc:
        raise fail(exc) from exc
    if as_json:
        typer.echo(report.to_json())
        return
    typer.echo(
        f"{report.board}: max {report.max_step_rate_hz:.0f} steps/s, worst {report.worst_late_us:.2f} µs late, "
        f"mean {report.mean_late_us:.3f} µs; queue {report.queue_capacity_segments} segments = "
        f"{report.queue_seconds_at_max_rate:.2f} s of the fastest plan; flash {report.flash_bytes} B, "
        f"RAM {report.ram_bytes} B"
    )
    typer.echo(report.note)
