"""One catalogue of the protocol's numbers (firmware/messages.json): the firmware's header is generated from it
and the Python driver's tables must say the same; each test names the fix when they differ."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from tankside.drivers import protocol as p

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
CATALOGUE = json.loads((FIRMWARE / "messages.json").read_text())


def test_messages_h_is_generated_from_the_catalogue() -> None:
    proc = subprocess.run(
        [sys.executable, str(FIRMWARE / "tools" / "gen_messages.py"), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr + " (fix: python3 firmware/tools/gen_messages.py)"


@pytest.mark.parametrize("name", ["Cmd", "Evt", "Result", "Fault", "ConfigKey"])
def test_python_tables_match_the_catalogue(name: str) -> None:
    table = {m.name: int(m.value) for m in getattr(p, name)}
    assert table == CATALOGUE[name], f"drivers/protocol.py {name} differs from firmware/messages.json"


def test_constants_match_the_catalogue() -> None:
    assert CATALOGUE["constants"] == {"RESPONSE_BIT": p.RESPONSE_BIT, "SEGMENTS_PER_APPEND": p.SEGMENTS_PER_APPEND}


def test_the_check_notices_a_stale_header(tmp_path: Path) -> None:
    """The generator's check is not vacuous: a header one number off is reported stale."""
    sys.path.insert(0, str(FIRMWARE / "tools"))
    try:
        import gen_messages as gm
    finally:
        sys.path.pop(0)
    text = gm.render(CATALOGUE)
    assert "kHello = 0x01," in text and "kCfgBoardMaxStepRateHz = 19," in text and "kCfgKeyCount = 20," in text
    bad = json.loads(json.dumps(CATALOGUE))
    bad["Cmd"]["CLEAR"] = 0x11
    assert gm.render(bad) != text
