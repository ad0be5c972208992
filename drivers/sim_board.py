"""Launches the firmware simulator (``firmware/build/rig_sim``) on a Unix socket or a pseudo-terminal.

The simulator is the real controller code compiled for the PC; it prints ``SOCKET PATH`` (``PTY /dev/pts/N``
with ``cable="pty"``) and then behaves like a board on that port.  The socket is the default cable: a pty hands
bytes over through a kernel worker at normal priority, which a loaded PC delays by hundreds of milliseconds
(false WATCHDOG faults; see ``firmware/sim/rig_sim.cpp``); ``TANKSIDE_SIM_CABLE=pty`` chooses the pty.
``speed`` is simulated seconds per wall second (fast-forward).
The probe on its rail reads ``offset + gain * level_mm + noise`` ADC counts (level = -rail position).
``trigger_out`` wires the simulator's camera trigger line to simulated GigE Vision cameras (``tankside sim gige``
prints its ``trigger_in`` address): every rising edge is one UDP datagram to each ``HOST:PORT``; the default
comes from the environment variable ``TANKSIDE_SIM_TRIGGER_OUT`` (comma-separated).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from .errors import BoardNotFound
from .socket_port import UNIX_PREFIX

FIRMWARE_DIR = Path(__file__).resolve().parents[1] / "firmware"
SIM_EXE = FIRMWARE_DIR / "build" / "rig_sim"


def ensure_simulator_built() -> Path:
    """Build the simulator with ``make -C firmware`` if it is missing or older than its sources; the environment
    variable ``TANKSIDE_RIG_SIM`` names another, already built simulator (another firmware build) instead."""
    other = os.environ.get("TANKSIDE_RIG_SIM")
    if other:
        if not os.access(other, os.X_OK):
            raise BoardNotFound(f"TANKSIDE_RIG_SIM={other!r} is not an executable firmware simulator")
        return Path(other)
    sources = [*FIRMWARE_DIR.glob("src/*"), *FIRMWARE_DIR.glob("sim/*")]
    if SIM_EXE.exists() and all(s.stat().st_mtime <= SIM_EXE.stat().st_mtime for s in sources):
        return SIM_EXE
    if shutil.which("g++") is None or shutil.which("make") is None:
        raise BoardNotFound("firmware simulator not built and g++/make are missing (docker/system-deps.sh)")
    proc = subprocess.run(["make", "-C", str(FIRMWARE_DIR), "build/rig_sim"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise BoardNotFound(f"firmware simulator failed to build:\n{proc.stderr[-2000:]}")
    return SIM_EXE


TRIGGER_OUT_ENV = "TANKSIDE_SIM_TRIGGER_OUT"
CABLE_ENV = "TANKSIDE_SIM_CABLE"
CABLES = ("socket", "pty")


def _env_trigger_out() -> tuple[str, ...]:
    return tuple(a.strip() for a in os.environ.get(TRIGGER_OUT_ENV, "").split(",") if a.strip())


@dataclass
class SimOptions:
    """Simulator command-line options (see firmware/sim/rig_sim.cpp)."""

    speed: float = 1.0
    probe_gain: float = 200.0  # ADC counts per mm of water level
    probe_offset: float = 32768.0  # ADC counts at level 0
    probe_noise: float = 3.0  # ADC counts, 1 sigma
    seed: int = 1
    steps_per_mm: float = 500.0
    switch_mm: float = -5.0
    step_log: str | None = None
    board_max_step_rate_hz: int = 0  # a board that cannot step faster (0: no ceiling), as the AVR port's 15 kHz
    trigger_out: tuple[str, ...] = field(default_factory=_env_trigger_out)  # "HOST:PORT" of camera trigger inputs
    probe_wave: tuple[float, float] | None = None  # (mm, Hz): a regular wave at the probe (rig_sim --probe-wave)
    probe_channel_gains: tuple[float, ...] = ()  # counts per mm of probe input 0, 1, … (default probe_gain for all)
    cable: str = field(default_factory=lambda: os.environ.get(CABLE_ENV, "socket"))  # "socket" | "pty"

    def argv(self) -> list[str]:
        args = [
            "--speed",
            repr(self.speed),
            "--probe-gain",
            repr(self.probe_gain),
            "--probe-offset",
            repr(self.probe_offset),
            "--probe-noise",
            repr(self.probe_noise),
            "--seed",
            str(self.seed),
            "--steps-per-mm",
            repr(self.steps_per_mm),
            "--switch-mm",
            repr(self.switch_mm),
        ]
        if self.step_log:
            args += ["--step-log", self.step_log]
        if self.board_max_step_rate_hz:
            args += ["--board-max-step-rate", str(int(self.board_max_step_rate_hz))]
        if self.probe_wave is not None:
            args += ["--probe-wave", f"{self.probe_wave[0]!r}:{self.probe_wave[1]!r}"]
        for addr in self.trigger_out:
            args += ["--trigger-out", addr]
        if self.probe_channel_gains:
            args += ["--probe-channel-gains", ",".join(repr(float(g)) for g in self.probe_channel_gains)]
        return args


PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """The calling child gets SIGKILL when its parent (the thread that started it) ends: use as ``preexec_fn``."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


class SimulatedBoard:
    """A running simulator process; ``port`` is what :class:`~.serial_link.SerialLink` opens (``unix:PATH`` or
    the pty's path).  Use as a context manager."""

    def __init__(self, options: SimOptions | None = None) -> None:
        self.options = options or SimOptions()
        if self.options.cable not in CABLES:
            raise BoardNotFound(f"simulator cable {self.options.cable!r}: use one of {', '.join(CABLES)} ({CABLE_ENV})")
        exe = ensure_simulator_built()
        argv = [str(exe), *self.options.argv()]
        self._dir: tempfile.TemporaryDirectory[str] | None = None
        if self.options.cable == "socket":
            self._dir = tempfile.TemporaryDirectory(prefix="tankside-rig-")
            argv += ["--socket", os.path.join(self._dir.name, "uart")]
        # The parent-death signal follows the thread that started the child, so it is set only from a main
        # thread (the board-link process opens its simulator there): the simulator never outlives its process.
        on_main = threading.current_thread() is threading.main_thread()
        self._proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=die_with_parent if on_main else None,
        )
        assert self._proc.stdout is not None
        line = self._proc.stdout.readline().strip()
        kind, _, where = line.partition(" ")
        if kind not in ("PTY", "SOCKET") or not where:
            err = self._proc.stderr.read() if self._proc.stderr else ""
            self._proc.kill()
            raise BoardNotFound(f"firmware simulator did not start: {line!r} {err.strip()}")
        self.port = where if kind == "PTY" else UNIX_PREFIX + where  # what SerialLink opens

    @property
    def pid(self) -> int:
        return self._proc.pid

    def set_estop(self, active: bool) -> None:
        """Assert or release the simulated e-stop input (SIGUSR1 / SIGUSR2)."""
        os.kill(self._proc.pid, signal.SIGUSR1 if active else signal.SIGUSR2)

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        for stream in (self._proc.stdout, self._proc.stderr):
            if stream:
                stream.close()
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None

    def __enter__(self) -> SimulatedBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
