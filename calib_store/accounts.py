"""Accounts, API tokens and browser sessions in the store (revision 0003 ``auth``, :mod:`calib_store.tables`).

This module stores and looks up; it never sees a password or a token in clear beyond hashing the token:
password hashes are made by the caller (``backend.services.auth`` with argon2-cffi), tokens are stored as
the SHA-256 of the random value, so a copy of the database gives no one a working credential.

Roles, lowest to highest: ``viewer`` < ``engineer`` < ``releaser`` < ``admin``.  A token's ``scope`` is a
role cap: the token acts with the lower of its scope and its user's current role.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Literal, get_args, overload

from sqlalchemy import text
from sqlmodel import Session

from calib_store.errors import AlreadyExists, InvalidAccount, NotFound
from calib_store.rows import begin_write

Role = Literal["viewer", "engineer", "releaser", "admin"]
ROLES: tuple[Role, ...] = get_args(Role)
"""The roles, lowest first; each includes everything the lower ones may do."""
USER_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.@-]{0,63}$")
TOKEN_KINDS = ("api", "session")


@dataclass(frozen=True)
class User:
    """A stored account (no secrets)."""

    id: int
    name: str
    display_name: str
    role: Role
    has_password: bool
    oidc_subject: str | None
    disabled: bool
    created_at: datetime
    updated_at: datetime


@dataclass(frozen=True)
class Token:
    """A stored API token or browser session (its hash only)."""

    id: int
    user_id: int
    kind: str
    prefix: str
    label: str
    scope: str
    csrf_token: str | None
    created_at: datetime
    expires_at: datetime
    last_used_at: datetime | None
    revoked_at: datetime | None

    @property
    def active(self) -> bool:
        return self.revoked_at is None and self.expires_at > datetime.now(UTC)


def _now() -> datetime:
    return datetime.now(UTC)


def _iso(t: datetime) -> str:
    return t.astimezone(UTC).isoformat(timespec="microseconds")


@overload
def _dt(s: str) -> datetime: ...
@overload
def _dt(s: None) -> None: ...
def _dt(s: str | None) -> datetime | None:
    """The timestamp stored as ISO 8601 text, in UTC when it names no zone (None for a NULL column)."""
    if s is None:
        return None
    t = datetime.fromisoformat(s)
    return t if t.tzinfo else t.replace(tzinfo=UTC)


def hash_token(token: str) -> str:
    """SHA-256 (hex) of a token, as stored."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def role_rank(role: str) -> int:
    """0 for viewer … 3 for admin; :class:`InvalidAccount` for an unknown role."""
    try:
        return ROLES.index(role)
    except ValueError:
        raise InvalidAccount(f"role: {role!r} is not one of {', '.join(ROLES)}") from None


def lower_role(a: str, b: str) -> Role:
    """The lower of two roles; :class:`InvalidAccount` for an unknown role."""
    return ROLES[min(role_rank(a), role_rank(b))]


_UCOLS = "id, name, display_name, role, password_hash, oidc_subject, disabled, created_at, updated_at"


def _user(row) -> User:
    return User(
        id=row.id,
        name=row.name,
        display_name=row.display_name,
        role=row.role,
        has_password=row.password_hash is not None,
        oidc_subject=row.oidc_subject,
        disabled=bool(row.disabled),
        created_at=_dt(row.created_at),
        updated_at=_dt(row.updated_at),
    )


def _exec(session: Session, sql: str, params: dict | None = None):
    return session.connection().execute(text(sql), params or {})


def count_users(session: Session) -> int:
    """How many accounts exist."""
    return int(_exec(session, "SELECT COUNT(*) FROM auth_user").scalar_one())


def list_users(session: Session) -> list[User]:
    """Every account, by name."""
    return [_user(r) for r in _exec(session, f"SELECT {_UCOLS} FROM auth_user ORDER BY name")]


def find_user(session: Session, name: str) -> User | None:
    row = _exec(session, f"SELECT {_UCOLS} FROM auth_user WHERE name = :n", {"n": name}).first()
    return _user(row) if row else None


def get_user(session: Session, name: str) -> User:
    """The account ``name``; :class:`NotFound` if there is none."""
    u = find_user(session, name)
    if u is None:
        raise NotFound(f"user {name!r} not found")
    return u


def user_by_subject(session: Session, subject: str) -> User | None:
    row = _exec(session, f"SELECT {_UCOLS} FROM auth_user WHERE oidc_subject = :s", {"s": subject}).first()
    return _user(row) if row else None


def password_hash_of(session: Session, name: str) -> str | None:
    """The stored password hash of ``name`` (None: no such user or no password)."""
    row = _exec(session, "SELECT password_hash FROM auth_user WHERE name = :n", {"n": name}).first()
    return row.password_hash if row else None


def create_user(
    session: Session,
    name: str,
    role: str,
    *,
    password_hash: str | None = None,
    display_name: str = "",
    oidc_subject: str | None = None,
) -> User:
    """Create an account and commit.

    Raises
    ------
    InvalidAccount
        The name does not match ``USER_NAME_RE`` or the role is unknown.
    AlreadyExists
        The name (or the OpenID Connect subject) is taken.
    """
    if not USER_NAME_RE.match(name or ""):
        raise InvalidAccount(f"name: {name!r} must be 1-64 letters, digits or _ . @ - (not starting with . @ -)")
    role_rank(role)
    begin_write(session)
    if find_user(session, name) is not None:
        session.rollback()
        raise AlreadyExists(f"user {name!r} already exists")
    now = _iso(_now())
    try:
        _exec(
            session,
            "INSERT INTO auth_user (name, display_name, role, password_hash, oidc_subject, disabled, "
            "created_at, updated_at) VALUES (:n, :d, :r, :p, :s, 0, :t, :t)",
            {"n": name, "d": display_name, "r": role, "p": password_hash, "s": oidc_subject, "t": now},
        )
        session.commit()
    except Exception:
        session.rollback()
        raise
    return get_user(session, name)


def update_user(
    session: Session,
    name: str,
    *,
    role: str | None = None,
    disabled: bool | None = None,
    password_hash: str | None = None,
    display_name: str | None = None,
) -> User:
    """Change an account's role, disabled flag, password hash or display name, and commit.

    Disabling an account or changing its password revokes its browser sessions.
    """
    begin_write(session)
    try:
        user = get_user(session, name)
    except NotFound:
        session.rollback()
        raise
    sets, params = [], {"i": user.id, "t": _iso(_now())}
    if role is not None:
        role_rank(role)
        sets.append("role = :r")
        params["r"] = role
    if disabled is not None:
        sets.append("disabled = :x")
        params["x"] = int(disabled)
    if password_hash is not None:
        sets.append("password_hash = :p")
        params["p"] = password_hash
    if display_name is not None:
        sets.append("display_name = :d")
        params["d"] = display_name
    if not sets:
        session.rollback()
        return user
    try:
        _exec(session, f"UPDATE auth_user SET {', '.join(sets)}, updated_at = :t WHERE id = :i", params)
        if disabled or password_hash is not None:
            _exec(
                session,
                "UPDATE auth_token SET revoked_at = :t WHERE user_id = :i AND kind = 'session' AND revoked_at IS NULL",
                params,
            )
        session.commit()
    except Exception:
        session.rollback()
        raise
    return get_user(session, name)


# ----------------------------------------------------------------------------------------- tokens


_TCOLS = "id, user_id, kind, prefix, label, scope, csrf_token, created_at, expires_at, last_used_at, revoked_at"


def _token(row) -> Token:
    return Token(
        id=row.id,
        user_id=row.user_id,
        kind=row.kind,
        prefix=row.prefix,
        label=row.label,
        scope=row.scope,
        csrf_token=row.csrf_token,
        created_at=_dt(row.created_at),
        expires_at=_dt(row.expires_at),
        last_used_at=_dt(row.last_used_at),
        revoked_at=_dt(row.revoked_at),
    )


def issue_token(
    session: Session, user: User, *, kind: str = "api", scope: str | None = None, lifetime: timedelta, label: str = ""
) -> tuple[str, Token]:
    """Create a random token for ``user`` and commit; the token in clear (shown once) and its record.

    ``scope`` defaults to the user's role and may not exceed it.  Sessions also get a CSRF token.
    """
    if kind not in TOKEN_KINDS:
        raise InvalidAccount(f"kind: {kind!r} is not one of {TOKEN_KINDS}")
    scope = scope or user.role
    if role_rank(scope) > role_rank(user.role):
        raise InvalidAccount(f"scope: {scope!r} exceeds the role {user.role!r} of user {user.name!r}")
    if lifetime <= timedelta(0):
        raise InvalidAccount("expires: the lifetime must be positive")
    if len(label) > 200:
        raise InvalidAccount("label: at most 200 characters")
    secret = ("sc_" if kind == "api" else "ss_") + secrets.token_urlsafe(32)
    csrf = secrets.token_urlsafe(24) if kind == "session" else None
    now = _now()
    begin_write(session)
    try:
        res = _exec(
            session,
            "INSERT INTO auth_token (user_id, kind, token_hash, prefix, label, scope, csrf_token, "
            "created_at, expires_at) VALUES (:u, :k, :h, :p, :l, :s, :c, :t, :e) RETURNING id",
            {
                "u": user.id,
                "k": kind,
                "h": hash_token(secret),
                "p": secret[:10],
                "l": label,
                "s": scope,
                "c": csrf,
                "t": _iso(now),
                "e": _iso(now + lifetime),
            },
        )
        token_id = res.scalar_one()  # RETURNING: SQLite and PostgreSQL
        session.commit()
    except Exception:
        session.rollback()
        raise
    row = _exec(session, f"SELECT {_TCOLS} FROM auth_token WHERE id = :i", {"i": token_id}).one()
    return secret, _token(row)


def lookup_token(session: Session, secret: str) -> tuple[Token, User] | None:
    """The token and its user for a presented secret, or None (unknown).  Expiry and revocation are the
    caller's to check (``Token.active``), so that it can say which applies."""
    tcols = ", ".join(f"t.{c}" for c in _TCOLS.split(", "))
    ucols = ", ".join(f"u.{c} AS u_{c}" for c in _UCOLS.split(", "))
    row = _exec(
        session,
        f"SELECT {tcols}, {ucols} FROM auth_token t JOIN auth_user u ON u.id = t.user_id WHERE t.token_hash = :h",
        {"h": hash_token(secret)},
    ).first()
    if row is None:
        return None
    m = row._mapping
    user = User(
        id=m["u_id"],
        name=m["u_name"],
        display_name=m["u_display_name"],
        role=m["u_role"],
        has_password=m["u_password_hash"] is not None,
        oidc_subject=m["u_oidc_subject"],
        disabled=bool(m["u_disabled"]),
        created_at=_dt(m["u_created_at"]),
        updated_at=_dt(m["u_updated_at"]),
    )
    return _token(row), user


def touch_token(session: Session, token: Token, *, min_interval: timedelta = timedelta(minutes=1)) -> None:
    """Record the token's use (at most once per ``min_interval`` to keep reads cheap).

    Best effort: when another writer holds the database the stamp is skipped (the next use records it);
    a credential check never fails for want of a last-used time.
    """
    from sqlalchemy.exc import OperationalError

    now = _now()
    if token.last_used_at is not None and token.last_used_at >= now - min_interval:
        return
    before = _iso(now - min_interval)
    token_id = token.id
    try:
        begin_write(session)
        _exec(
            session,
            "UPDATE auth_token SET last_used_at = :t WHERE id = :i AND "
            "(last_used_at IS NULL OR last_used_at < :before)",
            {"t": _iso(now), "i": token_id, "before": before},
        )
        session.commit()
    except OperationalError:
        session.rollback()


def list_tokens(session: Session, user: User, *, kind: str = "api") -> list[Token]:
    """The user's tokens of ``kind``, newest first (revoked and expired included)."""
    rows = _exec(
        session,
        f"SELECT {_TCOLS} FROM auth_token WHERE user_id = :u AND kind = :k ORDER BY id DESC",
        {"u": user.id, "k": kind},
    )
    return [_token(r) for r in rows]


def revoke_token(session: Session, token_id: int, *, user: User | None = None, kind: str | None = None) -> Token:
    """Revoke token ``token_id`` (of ``user``, of ``kind`` when given) and commit; :class:`NotFound`
    otherwise (and nothing is revoked)."""
    begin_write(session)
    row = _exec(session, f"SELECT {_TCOLS} FROM auth_token WHERE id = :i", {"i": token_id}).first()
    if row is None or (user is not None and row.user_id != user.id) or (kind is not None and row.kind != kind):
        session.rollback()
        raise NotFound(f"token {token_id} not found")
    try:
        _exec(
            session,
            "UPDATE auth_token SET revoked_at = :t WHERE id = :i AND revoked_at IS NULL",
            {"t": _iso(_now()), "i": token_id},
        )
        session.commit()
    except Exception:
        session.rollback()
        raise
    return _token(_exec(session, f"SELECT {_TCOLS} FROM auth_token WHERE id = :i", {"i": token_id}).one())


def purge_expired_sessions(session: Session, *, older_than: timedelta = timedelta(days=7)) -> int:
    """Delete browser sessions that expired or were revoked more than ``older_than`` ago."""
    cut = _iso(_now() - older_than)
    try:
        begin_write(session)
        res = _exec(
            session,
            "DELETE FROM auth_token WHERE kind = 'session' AND "
            "(expires_at < :c OR (revoked_at IS NOT NULL AND revoked_at < :c))",
            {"c": cut},
        )
        _exec(session, "DELETE FROM auth_oidc_state WHERE created_at < :c", {"c": _iso(_now() - timedelta(minutes=15))})
        session.commit()
    except Exception:
        session.rollback()
        raise
    return res.rowcount


# ------------------------------------------------------------------------------- OpenID Connect state


def save_oidc_state(session: Session, state: str, nonce: str, code_verifier: str) -> None:
    try:
        begin_write(session)
        _exec(
            session,
            "INSERT INTO auth_oidc_state (state, nonce, code_verifier, created_at) VALUES (:s, :n, :v, :t)",
            {"s": state, "n": nonce, "v": code_verifier, "t": _iso(_now())},
        )
        session.commit()
    except Exception:
        session.rollback()
        raise


def pop_oidc_state(session: Session, state: str, *, max_age: timedelta = timedelta(minutes=10)):
    """``(nonce, code_verifier)`` of a pending login (used once), or None if unknown or too old."""
    try:
        begin_write(session)
        row = _exec(
            session, "SELECT nonce, code_verifier, created_at FROM auth_oidc_state WHERE state = :s", {"s": state}
        ).first()
        _exec(session, "DELETE FROM auth_oidc_state WHERE state = :s", {"s": state})
        session.commit()
    except Exception:
        session.rollback()
        raise
    if row is None or _dt(row.created_at) < _now() - max_age:
        return None
    return row.nonce, row.code_verifier


# -------------------------------------------------------------------------- deletion of released data


def delete_calibration_with_released(session: Session, name: str, *, actor: str, reason: str) -> int:
    """Delete calibration ``name`` including released versions (an administrator's decision with a reason).

    The deletion holds a row in ``auth_deletion_permit`` for the length of its transaction, which is what
    lets the frozen-delete triggers through; the row is gone when the transaction commits.  Returns the
    number of versions deleted.
    """
    if not reason.strip():
        raise InvalidAccount("reason: deleting a calibration with released versions needs a reason")
    from calib_store import repository

    try:
        begin_write(session)
        conn = session.connection()
        row = conn.execute(text("SELECT id, version_count FROM calib_calibration WHERE name = :n"), {"n": name}).first()
        if row is None:
            raise NotFound(f"calibration {name!r} not found")
        conn.execute(
            text("INSERT INTO auth_deletion_permit (calibration_id, reason, actor) VALUES (:c, :r, :a)"),
            {"c": row.id, "r": reason, "a": actor},
        )
        conn.execute(text("DELETE FROM calib_calibration WHERE id = :c"), {"c": row.id})
        conn.execute(text("DELETE FROM auth_deletion_permit WHERE calibration_id = :c"), {"c": row.id})
        conn.execute(text("DELETE FROM calib_blob WHERE hash NOT IN (SELECT hash FROM calib_blob_ref)"))
        session.commit()
    except Exception:
        session.rollback()
        raise
    repository.clear_caches()
    return int(row.version_count)
