"""One HTTP answer per domain error family: a route lets the library's error rise and the app answers
``{"detail": message}`` with the family's status, instead of each route mapping it by hand.

- :class:`~tankside.pipeline.errors.PipelineError` → 422: the analysis or plan refuses the input (the message
  names the value, its unit and the limit);
- :class:`~tankside.sessions.errors.SessionsError` → 422: a product, run file or archive request that cannot
  be served as asked;
- :class:`~tankside.drivers.errors.DriverError` → 503: a device did not answer or refused.

A route that means another status for its own case (404 for a missing run, 409 for a busy board) still says so
with ``HTTPException``; these handlers only replace the hand-written ``except … raise HTTPException(status,
str(exc))`` that matched the family's status anyway.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from tankside.drivers.errors import DriverError
from tankside.pipeline.errors import PipelineError
from tankside.sessions.errors import SessionsError

#: (error family, HTTP status), checked in this order.
STATUS_OF: tuple[tuple[type[Exception], int], ...] = ((PipelineError, 422), (SessionsError, 422), (DriverError, 503))


def _answer(status: int):
    async def handler(_request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=status)

    return handler


def add_error_handlers(app: FastAPI) -> None:
    """Register the handler of every family in :data:`STATUS_OF` on ``app``."""
    for family, status in STATUS_OF:
        app.add_exception_handler(family, _answer(status))
