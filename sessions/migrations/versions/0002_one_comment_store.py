"""One comment store: run comments move into the station's ``comments`` table (subject ``run/<id>``).

The station keeps reviewers' comments on anything in ``comments`` (``server/db.py``: id, at, user, subject,
text); the archive had its own ``archive_run_comments``.  This revision copies every run comment there with
subject ``run/<run_id>`` (same time, user and text), then drops ``archive_run_comments``.  When the archive's
database has no station tables yet (an archive opened by the CLI alone), ``comments`` is created with the
station's schema so the station adopts it.  Downgrade moves ``run/<id>`` comments of existing runs back.

Revision ID: 0002_one_comment_store
Revises: 0001_archive
"""

import sqlalchemy as sa
from alembic import op

revision = "0002_one_comment_store"
down_revision = "0001_archive"
branch_labels = None
depends_on = None


def _comments_table() -> sa.TableClause:
    return sa.table(
        "comments",
        sa.column("id", sa.Integer),
        sa.column("at", sa.DateTime),
        sa.column("user", sa.String),
        sa.column("subject", sa.String),
        sa.column("text", sa.Text),
    )


def upgrade() -> None:
    bind = op.get_bind()
    if "comments" not in sa.inspect(bind).get_table_names():
        op.create_table(
            "comments",
            sa.Column("id", sa.Integer, primary_key=True),
            sa.Column("at", sa.DateTime, nullable=False),
            sa.Column("user", sa.String(64), nullable=False),
            sa.Column("subject", sa.String(255), nullable=False),
            sa.Column("text", sa.Text, nullable=False),
        )
        op.create_index("ix_comments_subject", "comments", ["subject"])
    old = sa.table(
        "archive_run_comments",
        sa.column("id", sa.Integer),
        sa.column("run_id", sa.Integer),
        sa.column("at", sa.DateTime),
        sa.column("user", sa.String),
        sa.column("text", sa.Text),
    )
    rows = bind.execute(sa.select(old.c.run_id, old.c.at, old.c.user, old.c.text).order_by(old.c.id)).all()
    if rows:
        op.bulk_insert(
            _comments_table(),
            [{"at": at, "user": user, "subject": f"run/{run_id}", "text": text} for run_id, at, user, text in rows],
        )
    op.drop_index("ix_archive_run_comments_run_id", table_name="archive_run_comments")
    op.drop_table("archive_run_comments")


def downgrade() -> None:
    op.create_table(
        "archive_run_comments",
        sa.Column("id", sa.Integer, primary_key=True),
        sa.Column("run_id", sa.Integer, sa.ForeignKey("archive_runs.id", ondelete="CASCADE"), nullable=False),
        sa.Column("at", sa.DateTime, nullable=False),
        sa.Column("user", sa.String(64), nullable=False),
        sa.Column("text", sa.Text, nullable=False),
    )
    op.create_index("ix_archive_run_comments_run_id", "archive_run_comments", ["run_id"])
    bind = op.get_bind()
    c = _comments_table()
    runs = {r for (r,) in bind.execute(sa.text("SELECT id FROM archive_runs")).all()}
    back = []
    for at, user, subject, text in bind.execute(
        sa.select(c.c.at, c.c.user, c.c.subject, c.c.text).where(c.c.subject.like("run/%")).order_by(c.c.id)
    ).all():
        rid = subject.removeprefix("run/")
        if rid.isdigit() and int(rid) in runs:
            back.append({"run_id": int(rid), "at": at, "user": user, "text": text})
    if back:
        op.bulk_insert(
            sa.table(
                "archive_run_comments",
                sa.column("run_id", sa.Integer),
                sa.column("at", sa.DateTime),
                sa.column("user", sa.String),
                sa.column("text", sa.Text),
            ),
            back,
        )
