"""The firmware logic builds on the PC with -Wall -Wextra -Werror and its host unit tests pass."""

from __future__ import annotations

import subprocess
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"


def test_host_unit_tests_pass(firmware_build: Path) -> None:
    proc = subprocess.run(
        [str(firmware_build / "firmware_tests"), str(FIRMWARE / "vectors")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert " 0 failures" in proc.stdout
    checked = int(proc.stdout.split("vectors: ")[1].split()[0])
    assert checked >= 11  # the shared vector files were found and read


def _make_cxxflags() -> list[str]:
    """The compiler flags ``make -C firmware`` really uses (its CXXFLAGS, as make expands them)."""
    proc = subprocess.run(
        [
            "make",
            "-s",
            "-C",
            str(FIRMWARE),
            "--no-print-directory",
            "--eval=print-cxxflags: ; @echo $(CXXFLAGS)",
            "print-cxxflags",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return proc.stdout.split()


def test_build_turns_warnings_into_errors(firmware_build: Path, tmp_path: Path) -> None:
    """A source that only warns (an unused variable, a shadowed name) does not build with the firmware's flags,
    and does build without -Werror: so any warning in the firmware logic fails ``make``."""
    src = tmp_path / "warns.cpp"
    src.write_text("int f(int x) { int unused = 0; { int x = 1; return x; } }\n")
    flags = _make_cxxflags()
    assert "-Werror" in flags
    strict = subprocess.run(
        ["g++", *flags, "-c", str(src), "-o", str(tmp_path / "a.o")], capture_output=True, text=True, timeout=60
    )
    assert strict.returncode != 0 and "unused" in strict.stderr, strict.stderr
    loose = subprocess.run(
        ["g++", *[f for f in flags if f != "-Werror"], "-c", str(src), "-o", str(tmp_path / "b.o")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert loose.returncode == 0 and "warning" in loose.stderr, loose.stderr


def test_logic_has_no_arduino_headers() -> None:
    for src in (FIRMWARE / "src").glob("*"):
        text = src.read_text()
        assert "Arduino.h" not in text and "avr/" not in text, src
