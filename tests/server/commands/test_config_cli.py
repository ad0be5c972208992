"""Rig configuration validation and the serve / user commands."""

from __future__ import annotations

from pathlib import Path

import pytest
from tankside.server.cli import build_app
from tankside.server.config import RigConfig, load_config, parse_config
from tankside.server.db import Database
from tankside.server.errors import ConfigError
from tankside.server.security.accounts import verify
from typer.testing import CliRunner

REPO = Path(__file__).resolve().parents[3]


def test_example_rig_file_is_the_default_rig() -> None:
    cfg = load_config(REPO / "docker" / "rig.sim.toml")
    assert cfg.simulated
    assert cfg.effective() | {"source": None, "calibration": None} == RigConfig().effective()


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"tank": {"length_mm": -5}}, "tank.length_mm: Input should be greater than 0 (got -5)"),
        ({"tank": {"lenght_mm": 5}}, "tank.lenght_mm: unknown key"),
        ({"station": {"port": 70000}}, "station.port: Input should be less than or equal to 65535"),
        ({"cameras": [{"name": "a"}, {"name": "a"}]}, "camera names must be unique; repeated: a"),
        ({"cameras": [{"name": "cam0", "driver": "usb"}]}, "cameras.0.driver"),
        ({"tank": {"water_depth_mm": 900}}, "water_depth_mm 900.0 mm exceeds tank depth_mm 600.0 mm"),
        ({"wavemaker": {"max_speed_mm_s": "big"}}, "wavemaker.max_speed_mm_s"),
        ({"wavemaker": {"microstepping": 64}}, "micro-stepping 64 is outside the driver range 1..32"),
        ({"wavemaker": {"stroke_limit_mm": 4}}, "wavemaker.stroke_limit_mm"),
    ],
)
def test_bad_values_name_the_key(data: dict[str, object], needle: str) -> None:
    with pytest.raises(ConfigError) as exc:
        parse_config(data, "rig.toml")
    assert needle in str(exc.value) and str(exc.value).startswith("rig.toml: ")


def test_bad_toml_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "rig.toml"
    bad.write_text("[tank\nlength_mm = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "none.toml")


def test_effective_config_digest_changes_with_content() -> None:
    a, b = RigConfig(), parse_config({"grid": {"rows": 30}})
    assert a.digest() != b.digest() and a.digest() == RigConfig().digest()


def test_serve_rejects_bad_config_before_starting(tmp_path: Path) -> None:
    bad = tmp_path / "rig.toml"
    bad.write_text("[station]\nport = 0\n")
    r = CliRunner().invoke(build_app(), ["serve", "--config", str(bad), "--data", str(tmp_path)])
    assert r.exit_code == 2
    assert "station.port" in r.output


def test_every_station_command_has_help() -> None:
    for args in (["serve", "--help"], ["user", "--help"], ["user", "add", "--help"], ["user", "list", "--help"]):
        r = CliRunner().invoke(build_app(), args)
        assert r.exit_code == 0, (args, r.output)


def test_user_add_password_stdin(tmp_path: Path) -> None:
    app = build_app()
    args = ["user", "add", "ana", "--role", "supervisor", "--password-stdin", "--data", str(tmp_path)]
    r = CliRunner().invoke(app, args, input="a long password\n")
    assert r.exit_code == 0, r.output
    db = Database.in_data_dir(tmp_path)
    user = verify(db, "ana", "a long password")
    assert user is not None and user.role == "supervisor"
    assert verify(db, "ana", "a long passwor") is None
    r = CliRunner().invoke(
        app,
        ["user", "add", "bob", "--role", "boss", "--password-stdin", "--data", str(tmp_path)],
        input="a long password\n",
    )
    assert r.exit_code == 2 and "role 'boss' is not one of technician, supervisor, admin" in r.output
    r = CliRunner().invoke(
        app,
        ["user", "add", "bob", "--role", "technician", "--password-stdin", "--data", str(tmp_path)],
        input="short\n",
    )
    assert r.exit_code == 2 and "at least 10" in r.output
    r = CliRunner().invoke(app, ["user", "list", "--data", str(tmp_path)])
    assert "ana" in r.output and "bob" not in r.output
    db.close()
