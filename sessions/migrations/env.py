"""Alembic environment of the run archive: runs on the connection handed in by ``archive.migrate``."""

from __future__ import annotations

from alembic import context
from tankside.sessions.archive.index import VERSION_TABLE, ArchiveBase

connection = context.config.attributes.get("connection")
if connection is None:  # plain `alembic` command line: sqlalchemy.url from the ini
    from sqlalchemy import create_engine

    connection = create_engine(context.config.get_main_option("sqlalchemy.url") or "sqlite://").connect()

context.configure(
    connection=connection,
    target_metadata=ArchiveBase.metadata,
    version_table=VERSION_TABLE,
    render_as_batch=connection.dialect.name == "sqlite",
)
with context.begin_transaction():
    context.run_migrations()
