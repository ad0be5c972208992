"""Moved to :mod:`tankside.sessions.archive.journal` (a run directory's formats live with the archive).

Kept only so that ``server/soak.py`` (the lead's file) keeps importing ``Journal`` from here until its import
names the new place; delete this module then.  Nothing else may import it (tests/test_import_layers.py).
"""

from tankside.sessions.archive.journal import Journal

__all__ = ["Journal"]
