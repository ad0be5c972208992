"""One handler per domain error family (server/error_handlers.py): the status and body a route's uncaught
library error gets, on a small app and on the station's own app."""

from __future__ import annotations

import ast
import builtins
import importlib
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from station_helpers import make_config
from tankside.drivers.errors import DriverError
from tankside.pipeline.errors import AnalysisError, PipelineError
from tankside.server.app import create_app
from tankside.server.error_handlers import STATUS_OF, add_error_handlers
from tankside.server.errors import AccountError
from tankside.server.rig_board import BoardUnavailable
from tankside.server.security.lease import LeaseConflict
from tankside.sessions.errors import ArchiveError, NotFoundError, ProductError, SessionsError

ROUTES = Path(__file__).resolve().parents[2] / "server" / "routes"


@pytest.mark.parametrize(
    ("exc", "status"),
    [
        (AnalysisError("window 0:1 s holds 1.0 periods, below the 3 periods limit"), 422),
        (ProductError("run file 'x.nc' not found"), 422),
        (DriverError("no board at /dev/ttyNOPE"), 503),
        (NotFoundError("no campaign with id 7"), 404),  # a SessionsError, but the more specific class wins
        (ArchiveError("a campaign needs a name"), 422),
        (BoardUnavailable("rig controller at '/dev/ttyNOPE': no such port"), 503),
        (LeaseConflict("control is held by alice; ask for a hand-over to take it"), 409),
        (AccountError("password has 3 characters; at least 12 are required"), 422),
    ],
)
def test_family_error_answers_its_status_and_message(exc: Exception, status: int) -> None:
    app = FastAPI()
    add_error_handlers(app)

    @app.get("/fails")
    def fails() -> None:
        raise exc

    r = TestClient(app).get("/fails")
    assert r.status_code == status and r.json() == {"detail": str(exc)}


def test_the_station_app_has_every_family_handler(tmp_path: Path) -> None:
    app = create_app(make_config(tmp_path / "data"))
    families = {family for family, _status in STATUS_OF}
    assert families == {PipelineError, SessionsError, NotFoundError, DriverError, LeaseConflict, AccountError}
    assert families <= set(app.exception_handlers)
    app.state.station.close()


def status_for(exc_type: type[BaseException]) -> int | None:
    """The status the one handler gives ``exc_type`` (its most specific family), None when it has none."""
    table = dict(STATUS_OF)
    return next((table[c] for c in exc_type.__mro__ if c in table), None)


def handled_alike(exc_type: type[BaseException], status: int) -> bool:
    """Whether the handler answers ``status`` for ``exc_type`` and every family below it (``except
    SessionsError: 422`` is not what the handler does: a NotFoundError among them gets 404)."""
    below = [s for family, s in STATUS_OF if issubclass(family, exc_type)]
    return status_for(exc_type) == status and all(s == status for s in below)


def _resolve(node: ast.expr, names: dict[str, Any]) -> Any:
    """The object a name (``LeaseConflict``, ``pc.ProbeCalibrationError``, ``OSError``) in a route module means."""
    if isinstance(node, ast.Attribute):
        return getattr(_resolve(node.value, names), node.attr)
    assert isinstance(node, ast.Name), ast.unparse(node)
    return names[node.id] if node.id in names else getattr(builtins, node.id)


def hand_mappings(path: Path) -> list[tuple[int, list[type[BaseException]], int, bool]]:
    """(line, caught classes, status, body is str(exc)) of every ``except …: raise HTTPException(status, …)``."""
    module = importlib.import_module(f"tankside.server.routes.{path.stem}")
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ExceptHandler) or node.type is None:
            continue
        names = node.type.elts if isinstance(node.type, ast.Tuple) else [node.type]
        caught = [_resolve(n, vars(module)) for n in names]
        for stmt in node.body:
            call = stmt.exc if isinstance(stmt, ast.Raise) else None
            if isinstance(call, ast.Call) and ast.unparse(call.func) == "HTTPException" and call.args:
                status = call.args[0]
                if isinstance(status, ast.Constant) and isinstance(status.value, int):
                    plain = len(call.args) > 1 and ast.unparse(call.args[1]) == f"str({node.name})"
                    out.append((stmt.lineno, caught, status.value, plain))
    return out


@pytest.mark.parametrize("path", sorted(ROUTES.glob("*.py")), ids=lambda p: p.name)
def test_no_route_maps_by_hand_what_the_one_handler_answers(path: Path) -> None:
    """``except LeaseConflict as exc: raise HTTPException(409, str(exc))`` is what the handler does already."""
    same = [
        f"{path.name}:{line}: {[c.__name__ for c in caught]} -> {status} str(exc): let it reach the handler"
        for line, caught, status, plain in hand_mappings(path)
        if plain and all(handled_alike(c, status) for c in caught)
    ]
    assert not same, "\n".join(same)


def test_no_route_picks_a_status_from_the_message() -> None:
    """``404 if "no campaign" in str(exc) else 422``: a typed error (NotFoundError) says it instead."""
    found = [
        f"{p.name}:{n.lineno}"
        for p in sorted(ROUTES.glob("*.py"))
        for n in ast.walk(ast.parse(p.read_text()))
        if isinstance(n, ast.IfExp) and "in str(" in ast.unparse(n.test)
    ]
    assert not found, found


def test_the_finder_sees_a_redundant_mapping(tmp_path: Path) -> None:
    assert status_for(NotFoundError) == 404 and status_for(ProductError) == 422 and status_for(KeyError) is None
    assert handled_alike(LeaseConflict, 409) and handled_alike(ProductError, 422)
    assert not handled_alike(SessionsError, 422) and not handled_alike(DriverError, 400)
    mappings = hand_mappings(ROUTES / "cameras.py")  # DriverError -> 400 there: the camera refused a setting
    assert any(status == 400 and DriverError in caught and plain for _, caught, status, plain in mappings)
