"""``tankside sim gige`` in a subprocess for the recording tests: its ready line, its rig TOML, a clean stop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

TANKSIDE = str(Path(sys.executable).parent / "tankside")


def require_gige_sim() -> None:
    """Aravis' bindings, its headers and a C compiler (the simulator is built on first use); skipped where missing,
    failed under ``CI=true``."""
    import shutil

    from tankside.drivers.cameras.aravis import aravis_available

    ok, why = aravis_available()
    missing = [] if ok else [why]
    if not os.path.exists("/usr/include/aravis-0.8/arvgvfakecamera.h"):
        missing.append("libaravis-dev (Aravis headers) not installed")
    missing += [f"{t} not installed" for t in ("cc", "pkg-config", "g++", "make") if shutil.which(t) is None]
    if missing:
        msg = "; ".join(missing) + " (docker/system-deps.sh installs them)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def serials(tag: str) -> list[str]:
    """Two serials of this test process (tests of several engineers may run side by side on one host)."""
    k = f"{os.getpid() % 100000:05d}"
    return [f"{tag}{k}L", f"{tag}{k}R"]


@contextmanager
def sim_gige(tmp: Path, names: list[str], *extra: str, timeout_s: float = 120.0) -> Iterator[dict[str, Any]]:
    """Run ``tankside sim gige`` until the block ends; yields its ready line (``rig``: the rig TOML it wrote,
    ``proc``: the process)."""
    require_gige_sim()
    rig = tmp / "rig.gige.toml"
    args = [TANKSIDE, "sim", "gige", "--rig-out", str(rig), *extra]
    for s in names:
        args += ["--serial", s]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        end = time.monotonic() + timeout_s
        line = ""
        while time.monotonic() < end and not line:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                raise AssertionError(f"tankside sim gige exited {proc.returncode}: {proc.stderr.read()[-2000:]}")
        ready = json.loads(line)
        assert ready["ready"] is True and ready["serials"] == names
        yield {**ready, "proc": proc}
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
        for s in (proc.stdout, proc.stderr):
            if s is not None:
                s.close()
