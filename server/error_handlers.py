"""One HTTP answer per domain error family: a route lets the library's error rise and the app answers
``{"detail": message}`` with the family's status, instead of each route mapping it by hand.

- :class:`~tankside.pipeline.errors.PipelineError` → 422: the analysis or plan refuses the input (the message
  names the value, its unit and the limit);
- :class:`~tankside.sessions.errors.SessionsError` → 422: a product, run file or archive request that cannot
  be served as asked;
- :class:`~tankside.sessions.errors.NotFoundError` → 404: the session, run or campaign named does not exist;
- :class:`~tankside.drivers.errors.DriverError` → 503: a device did not answer or refused (the rig controller
  that cannot be opened, :class:`~tankside.server.rig_board.BoardUnavailable`, included);
- :class:`~tankside.server.security.lease.LeaseConflict` → 409: another user holds control;
- :class:`~tankside.server.errors.AccountError` → 422: an account name, role or password refused.

The most specific class wins (Starlette looks the exception's classes up in order), so a NotFoundError is 404
although it is a SessionsError.  A route that means another status for its own case (409 for a camera setting a
stopped device refuses, 400 for one the camera refuses) still says so with ``HTTPException``; these handlers
replace the hand-written ``except … raise HTTPException(status, str(exc))`` that matched the family's status
anyway (tests/server/test_error_handlers.py fails when one comes back).
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from tankside.drivers.errors import DriverError
from tankside.pipeline.errors import PipelineError
from tankside.server.errors import AccountError
from tankside.server.security.lease import LeaseConflict
from tankside.sessions.errors import NotFoundError, SessionsError

#: (error family, HTTP status); an exception gets the entry of its most specific class.
STATUS_OF: tuple[tuple[type[Exception], int], ...] = (
    (PipelineError, 422),
    (SessionsError, 422),
    (NotFoundError, 404),
    (DriverError, 503),
    (LeaseConflict, 409),
    (AccountError, 422),
)


def _answer(status: int):
    async def handler(_request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse({"detail": str(exc)}, status_code=status)

    return handler


def add_error_handlers(app: FastAPI) -> None:
    """Register the handler of every family in :data:`STATUS_OF` on ``app``."""
    for family, status in STATUS_OF:
        app.add_exception_handler(family, _answer(status))
