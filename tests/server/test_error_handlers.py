"""One handler per domain error family (server/error_handlers.py): the status and body a route's uncaught
library error gets, on a small app and on the station's own app."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from station_helpers import make_config
from tankside.drivers.errors import DriverError
from tankside.pipeline.errors import AnalysisError, PipelineError
from tankside.server.app import create_app
from tankside.server.error_handlers import STATUS_OF, add_error_handlers
from tankside.sessions.errors import ProductError, SessionsError


@pytest.mark.parametrize(
    ("exc", "status"),
    [
        (AnalysisError("window 0:1 s holds 1.0 periods, below the 3 periods limit"), 422),
        (ProductError("run file 'x.nc' not found"), 422),
        (DriverError("no board at /dev/ttyNOPE"), 503),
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
    assert families == {PipelineError, SessionsError, DriverError}
    assert families <= set(app.exception_handlers)
    app.state.station.close()
