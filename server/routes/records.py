"""Accounts (admin), audit log, comments, effective configuration and archive files."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, Field
from sqlalchemy import select
from tankside.server.db import ROLES, AuditEntry, Comment, User
from tankside.server.security import accounts
from tankside.server.security.auth import Principal, client_of, current_user, end_sessions_of, require_role
from tankside.server.security.paths import PathEscape, safe_join
from tankside.server.station import Station, get_station

router = APIRouter(prefix="/api")
admin = require_role("admin")


class NewUser(BaseModel):
    name: str = Field(min_length=1, max_length=64)
    role: str = Field(pattern="^(" + "|".join(ROLES) + ")$")
    password: str = Field(min_length=1, max_length=1024)


class NewComment(BaseModel):
    subject: str = Field(min_length=1, max_length=255)
    text: str = Field(min_length=1, max_length=10_000)


@router.get("/users")
def list_users(_: Principal = Depends(admin), st: Station = Depends(get_station)) -> dict[str, Any]:
    with st.db.session() as s:
        users = s.scalars(select(User).order_by(User.name)).all()
        return {"users": [{"name": u.name, "role": u.role, "active": u.active} for u in users]}


@router.post("/users", status_code=201)
def add_user(
    body: NewUser, request: Request, p: Principal = Depends(admin), st: Station = Depends(get_station)
) -> dict[str, str]:
    accounts.add_user(st.db, body.name, body.role, body.password)  # AccountError: 422 (server/error_handlers.py)
    st.db.audit(p.name, "user.add", target=body.name, client=client_of(request), role=body.role)
    return {"name": body.name, "role": body.role}


@router.post("/users/{name}/disable")
def disable_user(
    name: str, request: Request, p: Principal = Depends(admin), st: Station = Depends(get_station)
) -> dict[str, str]:
    """Disable an account and end its sessions."""
    with st.db.session() as s:
        user = s.scalar(select(User).where(User.name == name))
        if user is None:
            raise HTTPException(404, f"no user named {name!r}")
        user.active = False
        uid = user.id
    end_sessions_of(st.db, uid)
    st.db.audit(p.name, "user.disable", target=name, client=client_of(request))
    return {"name": name, "status": "disabled"}


@router.get("/audit")
def audit_log(
    limit: int = Query(100, ge=1, le=1000),
    _: Principal = Depends(current_user),
    st: Station = Depends(get_station),
) -> dict[str, Any]:
    """The newest ``limit`` audit entries, newest first."""
    with st.db.session() as s:
        rows = s.scalars(select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)).all()
        return {
            "entries": [
                {
                    "at": r.at.isoformat() + "Z",
                    "user": r.user,
                    "action": r.action,
                    "target": r.target,
                    "detail": r.detail,
                    "client": r.client,
                }
                for r in rows
            ]
        }


@router.get("/comments")
def list_comments(
    subject: str | None = Query(None, max_length=255),
    _: Principal = Depends(current_user),
    st: Station = Depends(get_station),
) -> dict[str, Any]:
    with st.db.session() as s:
        q = select(Comment).order_by(Comment.id)
        if subject is not None:
            q = q.where(Comment.subject == subject)
        return {
            "comments": [
                {
                    "id": c.id,
                    "at": c.at.isoformat() + "Z",
                    "user": c.user,
                    "subject": c.subject,
                    "text": c.text,
                }
                for c in s.scalars(q).all()
            ]
        }


@router.post("/comments", status_code=201)
def add_comment(
    body: NewComment,
    request: Request,
    p: Principal = Depends(current_user),
    st: Station = Depends(get_station),
) -> dict[str, Any]:
    """Any signed-in user may comment (supervisors review by commenting)."""
    with st.db.session() as s:
        c = Comment(user=p.name, subject=body.subject, text=body.text)
        s.add(c)
        s.flush()
        cid = c.id
    st.db.audit(p.name, "comment.add", target=body.subject, client=client_of(request))
    return {"id": cid}


@router.get("/config")
def effective_config(_: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    """The effective rig configuration and its stored snapshot id."""
    return {"id": st.config_id, "digest": st.config.digest(), "config": st.config.effective()}


@router.get("/files/{path:path}")
def archive_file(path: str, _: Principal = Depends(current_user), st: Station = Depends(get_station)) -> Any:
    """A file of the run archive (``<data>/runs/<path>``); nothing outside it is reachable."""
    try:
        target = safe_join(st.runs_dir, path)
    except PathEscape as exc:
        raise HTTPException(404, str(exc)) from None
    if not target.is_file():
        raise HTTPException(404, f"no file {path!r} in the archive")
    return FileResponse(target)
