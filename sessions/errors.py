"""Exception family of ``tankside.sessions``.

Messages carry the offending value, its unit and the limit it broke.
"""


class SessionsError(Exception):
    """Base of every error raised by ``tankside.sessions``."""


class ProductError(SessionsError):
    """A run or product file is missing, malformed, or does not follow its contract."""


class FrameSourceError(SessionsError):
    """Input frames are missing, unreadable, or the two cameras' counts differ."""


class OutputError(SessionsError):
    """An output file could not be written (nothing partial is left behind)."""


class ArchiveError(SessionsError):
    """An archive lookup or update names something that does not exist or is not allowed."""


class NotFoundError(ArchiveError):
    """The session, run or campaign named does not exist (the server answers 404: server/error_handlers.py)."""


class RecordingError(SessionsError):
    """A recording cannot start (disk, rate, plan) or stopped early; the message says why."""
