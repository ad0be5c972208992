"""``tankside sim gige``'s rig TOML: the GVSP packet size it sets, and a size loopback cannot carry refused."""

from __future__ import annotations

import subprocess
import tomllib
from pathlib import Path

from rec_helpers import TANKSIDE
from tankside.server.commands.sim import rig_toml
from tankside.server.config import parse_config


def test_the_rig_file_carries_the_packet_size_and_parses(tmp_path: Path) -> None:
    text = rig_toml(["L", "R"], 2048, 1536, 27, 50, tmp_path / "cal.json", "127.0.0.1:40000", 64000)
    cfg = parse_config(tomllib.loads(text), "rig.gige.toml")
    assert [c.packet_size for c in cfg.cameras] == [64000, 64000]
    assert [(c.width_px, c.height_px) for c in cfg.cameras] == [(2048, 1536), (2048, 1536)]


def test_a_packet_size_over_loopbacks_mtu_is_refused_before_anything_starts(tmp_path: Path) -> None:
    p = subprocess.run(
        [*TANKSIDE, "sim", "gige", "--serial", "L", "--packet-size", "70000", "--rig-out", str(tmp_path / "r.toml")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2, p.stdout + p.stderr
    assert "--packet-size 70000 B must be within 576-65000 B" in p.stdout + p.stderr
    assert not (tmp_path / "r.toml").exists()
