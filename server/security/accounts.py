"""Accounts: create users, check passwords (argon2id), list users.

Names are 1–64 characters of letters, digits, ``.``, ``_`` and ``-``.  Passwords are at least
:data:`MIN_PASSWORD` characters and must not be easy to guess: zxcvbn (Dropbox's estimator, its lists of
the 30 000 most common passwords, names and words ship inside the package) must rate them at least
:data:`MIN_STRENGTH` of 4 (about 10^8 guesses), so ``aaaaaaaaaa``, ``password123`` or the account's own name
are refused.  A failed check raises :class:`AccountError` naming the value and the limit, and changes nothing.
"""

from __future__ import annotations

import re
import secrets

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import func, select
from sqlalchemy.exc import SQLAlchemyError
from tankside.server.db import ROLES, Database, User
from tankside.server.errors import AccountError

MIN_PASSWORD = 10
MIN_STRENGTH = 3  # zxcvbn score 0–4; 3: "safely unguessable", about 10^8 guesses or more
_NAME = re.compile(r"^[A-Za-z0-9._-]{1,64}$")
_hasher = PasswordHasher()
#: A valid hash of a random password, verified on unknown names so timing does not reveal them.
_DUMMY_HASH = _hasher.hash(secrets.token_urlsafe(16))


def check_new(name: str, role: str, password: str) -> None:
    """Raise :class:`AccountError` unless name, role and password are acceptable."""
    if not _NAME.match(name):
        raise AccountError(f"user name {name!r} is not allowed: use 1–64 letters, digits, '.', '_' or '-'")
    if role not in ROLES:
        raise AccountError(f"role {role!r} is not one of {', '.join(ROLES)}")
    if len(password) < MIN_PASSWORD:
        raise AccountError(f"password has {len(password)} characters; at least {MIN_PASSWORD} are required")
    check_strength(password, name)


def check_strength(password: str, name: str = "") -> None:
    """Raise :class:`AccountError` when zxcvbn rates ``password`` below :data:`MIN_STRENGTH` (its reason given)."""
    from zxcvbn import zxcvbn  # its frequency lists take seconds to load: only when a password is set

    r = zxcvbn(password[:200], user_inputs=[name, "tankside", "station", "technician", "supervisor", "admin"])
    if r["score"] < MIN_STRENGTH:
        common = any(m.get("dictionary_name") == "passwords" for m in r["sequence"])
        why = r["feedback"]["warning"] or (
            "it is one of the most common passwords" if common else "it follows a pattern that is easy to guess"
        )
        hint = " ".join(r["feedback"]["suggestions"][:1])
        raise AccountError(
            f"password is too easy to guess (strength {r['score']} of 4, at least {MIN_STRENGTH} "
            f"required): {why.rstrip('.')}. {hint or 'A few unrelated words work well.'}"
        )


def add_user(db: Database, name: str, role: str, password: str) -> User:
    """Create an account; the name must be new."""
    check_new(name, role, password)
    with db.session() as s:
        if s.scalar(select(User).where(User.name == name)) is not None:
            raise AccountError(f"user {name!r} already exists")
        user = User(name=name, role=role, password_hash=_hasher.hash(password))
        s.add(user)
    db.audit("cli", "user.add", target=name, role=role)
    return user


def verify(db: Database, name: str, password: str) -> User | None:
    """The active user when ``password`` matches, else None (constant work for unknown names)."""
    with db.session() as s:
        user = s.scalar(select(User).where(User.name == name, User.active.is_(True)))
        stored = user.password_hash if user is not None else _DUMMY_HASH
        try:
            _hasher.verify(stored, password)
        except (VerificationError, InvalidHashError):
            return None
        if user is None:
            return None
        needs_rehash = _hasher.check_needs_rehash(stored)
    if needs_rehash:  # a separate write: a full disk must not turn a right password into an error
        try:
            with db.session() as s:
                fresh = s.get(User, user.id)
                if fresh is not None:
                    fresh.password_hash = _hasher.hash(password)
        except SQLAlchemyError:
            pass
    return user


def count_users(db: Database) -> int:
    with db.session() as s:
        return int(s.scalar(select(func.count()).select_from(User)) or 0)


def ensure_first_accounts(db: Database) -> dict[str, str]:
    """On a fresh database create ``admin`` and ``technician`` with random passwords.

    Returns ``{name: password}`` for the caller to print once (empty when accounts exist).
    """
    if count_users(db) > 0:
        return {}
    created = {}
    for name, role in (("admin", "admin"), ("technician", "technician")):
        pw = secrets.token_urlsafe(12)
        while True:  # 16 random characters: practically always strong; drawn again on the rare miss
            try:
                check_new(name, role, pw)
                break
            except AccountError:
                pw = secrets.token_urlsafe(12)
        add_user(db, name, role, pw)
        created[name] = pw
    return created
