"""Who may do what: sign-in, the route→role table, policies, throttling.

One table, :data:`ROUTE_ROLES`, names the least role each API operation (by its OpenAPI ``operationId``)
needs; one dependency, :func:`authorize`, installed on the whole application, applies it to every
request: it identifies the caller (session cookie, ``Authorization: Bearer`` token, or the local user with
``SHIFTCAL_AUTH=off``), checks the CSRF token of cookie-authenticated writes, the role, the per-user rate
limits and the data policies (read-only calibrations, four-eyes release), and leaves the
:class:`Principal` on ``request.state.principal``.  A route of the OpenAPI schema missing from the table
is refused (fail closed); ``tests/api/test_auth_roles.py`` walks the schema so that none is missed.

Roles: ``viewer`` (read, run simulations and sweeps) < ``engineer`` (create calibrations and versions,
import) < ``releaser`` (release, i.e. mark a version as the reference) < ``admin`` (users, roles,
deletion).  Passwords are hashed with argon2id (argon2-cffi).
"""

from __future__ import annotations

import getpass
import logging
import secrets
import threading
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Annotated, Literal, overload

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from fastapi import Depends, Request
from limits import RateLimitItemPerSecond, storage, strategies
from sqlmodel import Session

from backend.services.errors import Forbidden, TooManyRequests, Unauthenticated
from calib_store import accounts
from calib_store.accounts import ROLES, Role, role_rank

log = logging.getLogger("shiftcal.auth")

PUBLIC = "public"
Via = Literal["session", "token", "local"]
"""How a request is signed in: browser session cookie, API token, or nobody (auth off: the local user)."""
"""No sign-in needed."""

ROUTE_ROLES: dict[str, str] = {
    # health and sign-in
    "health": PUBLIC,
    "auth_config": PUBLIC,
    "login": PUBLIC,
    "oidc_login": PUBLIC,
    "oidc_callback": PUBLIC,
    "logout": "viewer",
    "whoami": "viewer",
    "list_tokens": "viewer",
    "create_token": "viewer",
    "revoke_token": "viewer",
    # reading calibrations
    "list_calibrations": "viewer",
    "get_calibration": "viewer",
    "list_versions": "viewer",
    "get_version": "viewer",
    "diff_versions": "viewer",
    "parameter_history": "viewer",
    "parameter_values": "viewer",
    "version_release": "viewer",
    "export_version": "viewer",
    # changing calibrations
    "create_calibration": "engineer",
    "create_version": "engineer",
    "change_parameter_definition": "engineer",
    "import_calibration": "engineer",
    "preview_import": "engineer",  # parses a file and diffs it against a version; writes nothing
    "release_version": "releaser",
    "delete_calibration": "admin",
    # scenarios, simulations, comparisons, sweeps
    "list_scenarios": "viewer",
    "get_scenario": "viewer",
    "create_simulation": "viewer",
    "list_simulations": "viewer",
    "get_simulation": "viewer",
    "get_trace": "viewer",
    "simulation_channels": "viewer",
    "compare_runs": "viewer",
    "create_sweep": "viewer",
    "list_sweeps": "viewer",
    "get_sweep": "viewer",
    "sweep_events": "viewer",
    # accounts and the audit log
    "list_users": "admin",
    "create_user": "admin",
    "update_user": "admin",
    "list_audit": "releaser",
    "export_audit": "releaser",
    "verify_audit": "releaser",
}
"""The least role of every API operation (``operationId``), or :data:`PUBLIC`."""

WRITES_TO_CALIBRATION = {
    "create_version",
    "change_parameter_definition",
    "import_calibration",
    "release_version",
    "delete_calibration",
}
"""Operations that change the calibration named by the ``name`` path parameter."""

RATE_LIMITED = {"create_simulation": "simulations_per_minute", "create_sweep": "sweeps_per_minute"}
"""Per-user rate limits: operation → the setting giving its requests per minute."""

SESSION_COOKIE = "shiftcal_session"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}

_hasher = PasswordHasher()
_DUMMY_HASH = _hasher.hash(secrets.token_urlsafe(16))


def hash_password(password: str) -> str:
    """argon2id hash of ``password`` (at least 8 characters)."""
    if len(password) < 8:
        raise accounts.InvalidAccount("password: at least 8 characters")
    if len(password) > 1024:
        raise accounts.InvalidAccount("password: at most 1024 characters")
    return _hasher.hash(password)


def verify_password(stored_hash: str | None, password: str) -> bool:
    """Whether ``password`` matches; takes as long for an unknown user (``stored_hash`` None)."""
    try:
        return _hasher.verify(stored_hash or _DUMMY_HASH, password) and stored_hash is not None
    except (VerificationError, InvalidHashError):
        return False


@dataclass(frozen=True)
class Principal:
    """Who is making a request.

    Attributes
    ----------
    name : str
        The user name recorded with every change.
    role : str
        The role this request acts with: the user's role, capped by the token's scope.
    via : str
        ``session`` (browser cookie), ``token`` (API token), ``local`` (auth off).
    token_id : int or None
        The session or API token used.
    csrf_token : str or None
        The session's CSRF token (sessions only).
    """

    name: str
    role: Role
    via: Via
    user_role: Role
    token_id: int | None = None
    csrf_token: str | None = None
    display_name: str = ""
    expires_at: datetime | None = None

    def may(self, role: str) -> bool:
        return role_rank(self.role) >= role_rank(role)


def _settings(request: Request):
    s = getattr(request.app.state, "settings", None)
    if s is None:
        from backend.settings import get_settings

        s = get_settings()
    return s


def local_user_name(settings) -> str:
    """The name recorded with auth off: ``SHIFTCAL_LOCAL_USER`` or the operating-system user."""
    if settings.local_user:
        return settings.local_user
    try:
        return getpass.getuser() or "local"
    except Exception:  # noqa: BLE001 - no user database entry (containers)
        return "local"


def unauthorized(message: str) -> Unauthenticated:
    return Unauthenticated(message)


def _bearer(request: Request) -> str | None:
    h = request.headers.get("authorization")
    if not h:
        return None
    scheme, _, value = h.partition(" ")
    if scheme.lower() != "bearer" or not value.strip():
        raise unauthorized("Authorization: use 'Bearer <token>' with a personal API token")
    return value.strip()


@overload
def authenticate(request: Request, *, required: Literal[True] = True) -> Principal: ...
@overload
def authenticate(request: Request, *, required: bool) -> Principal | None: ...
def authenticate(request: Request, *, required: bool = True) -> Principal | None:
    """The caller of ``request``; 401 naming why for a bad, expired or revoked credential.

    An ``Authorization: Bearer`` token wins over the session cookie.  With auth off every caller is the
    local user with the admin role.
    """
    settings = _settings(request)
    if not settings.auth_on:
        return Principal(name=local_user_name(settings), role="admin", via="local", user_role="admin")
    bearer = _bearer(request)
    secret = bearer or request.cookies.get(SESSION_COOKIE)
    if not secret:
        if required:
            raise unauthorized("sign in first: no session cookie and no 'Authorization: Bearer' token")
        return None
    with Session(request.app.state.engine) as session:
        found = accounts.lookup_token(session, secret)
        if found is None:
            raise unauthorized("unknown token or session: sign in again")
        token, user = found
        if bearer and token.kind != "api":
            raise unauthorized("a session cannot be used as a bearer token; create an API token")
        if not bearer and token.kind != "session":
            raise unauthorized("unknown session: sign in again")
        what = "API token" if token.kind == "api" else "session"
        if token.revoked_at is not None:
            raise unauthorized(f"this {what} was revoked")
        if token.expires_at <= datetime.now(UTC):
            raise unauthorized(f"this {what} expired at {token.expires_at.isoformat(timespec='seconds')}")
        if user.disabled:
            raise unauthorized(f"account {user.name!r} is disabled")
        accounts.touch_token(session, token)
    return Principal(
        name=user.name,
        role=accounts.lower_role(token.scope, user.role),
        user_role=user.role,
        via="session" if token.kind == "session" else "token",
        token_id=token.id,
        csrf_token=token.csrf_token,
        display_name=user.display_name,
        expires_at=token.expires_at,
    )


class Throttle:
    """Moving-window counters (``limits``) for login failures and per-user request rates, per process."""

    def __init__(self) -> None:
        self._storage = storage.MemoryStorage()
        self._limiter = strategies.MovingWindowRateLimiter(self._storage)
        self._lock = threading.Lock()

    def hit(self, key: str, amount: int, window_s: float) -> float | None:
        """Count one event; None if within ``amount`` per ``window_s``, else the seconds until allowed."""
        item = RateLimitItemPerSecond(amount, max(1, int(round(window_s))))
        with self._lock:
            if self._limiter.hit(item, key):
                return None
            return self._retry_after(item, key)

    def blocked(self, key: str, amount: int, window_s: float) -> float | None:
        """Like :meth:`hit` without counting: None if another event is allowed."""
        item = RateLimitItemPerSecond(amount, max(1, int(round(window_s))))
        with self._lock:
            if self._limiter.test(item, key):
                return None
            return self._retry_after(item, key)

    def _retry_after(self, item, key: str) -> float:
        import time

        stats = self._limiter.get_window_stats(item, key)
        return max(1.0, stats.reset_time - time.time())

    def reset(self, key: str, amount: int, window_s: float) -> None:
        item = RateLimitItemPerSecond(amount, max(1, int(round(window_s))))
        with self._lock:
            self._limiter.clear(item, key)


def throttle_of(app) -> Throttle:
    t = getattr(app.state, "throttle", None)
    if t is None:
        t = app.state.throttle = Throttle()
    return t


def too_many(message: str, retry_after_s: float) -> TooManyRequests:
    return TooManyRequests(message, int(retry_after_s + 0.999))


def _check_policies(request: Request, op: str, principal: Principal) -> None:
    settings = _settings(request)
    name = request.path_params.get("name")
    if op in WRITES_TO_CALIBRATION and name in settings.read_only_calibrations:
        raise Forbidden(
            f"calibration {name!r} is read-only: copy it (POST /api/calibrations with "
            f"from_calibration={name!r}) and change the copy"
        )
    # the four-eyes release is the store's (calib_store.edits.release_version): checked on the number the
    # route parsed, under the calibration's lock, in the release's own transaction
    limit_setting = RATE_LIMITED.get(op)
    if limit_setting:
        per_min = int(getattr(settings, limit_setting))
        wait = throttle_of(request.app).hit(f"rate:{op}:{principal.name}", per_min, 60)
        if wait is not None:
            raise too_many(
                f"rate limit: at most {per_min} {op.removeprefix('create_')} requests a minute per "
                f"user; retry in {int(wait + 0.999)} s",
                wait,
            )


def authorize(request: Request) -> Principal | None:
    """The one access check of every route (installed on the app): role from :data:`ROUTE_ROLES`.

    Routes outside the OpenAPI schema (the dashboard shell, static files, the API docs) are public.
    """
    route = request.scope.get("route")
    op: str = getattr(route, "operation_id", None) or ""
    if route is None or not getattr(route, "include_in_schema", True):
        return None
    need = ROUTE_ROLES.get(op)
    if need is None:
        log.error("route %s (%s) has no role in ROUTE_ROLES: refused", getattr(route, "path", "?"), op or None)
        raise Forbidden("this route declares no role and is refused")
    if need == PUBLIC:
        try:  # who it is matters only for the audit trail here: never fail a public route on it
            principal = authenticate(request, required=False)
        except Exception:  # noqa: BLE001 - a bad credential, or a database that is down (health)
            principal = None
        request.state.principal = principal
        return principal
    principal = authenticate(request)
    request.state.principal = principal  # the audit trail names who was refused, too
    if principal.via == "session" and request.method not in SAFE_METHODS:
        sent = request.headers.get(CSRF_HEADER.lower())
        if not sent or not principal.csrf_token or not secrets.compare_digest(sent, principal.csrf_token):
            raise Forbidden(
                f"CSRF check failed: a signed-in browser request that changes data must carry "
                f"the {CSRF_HEADER} header of its session"
            )
    if not principal.may(need):
        raise Forbidden(f"{op} needs the role {need!r}; {principal.name!r} acts as {principal.role!r}")
    _check_policies(request, op, principal)
    return principal


def current_principal(request: Request, _checked: Annotated[Principal | None, Depends(authorize)]) -> Principal:
    """The signed-in caller (after :func:`authorize`); 401 if the route let an anonymous caller through."""
    p = getattr(request.state, "principal", None)
    if p is None:
        raise unauthorized("sign in first")
    return p


Actor = Annotated[Principal, Depends(current_principal)]
"""Route parameter type: the signed-in caller, whose name is recorded with the change."""


# ------------------------------------------------------------------------------------ first start


def ensure_admin(engine, settings) -> str | None:
    """With auth on and no accounts: create ``admin`` with ``SHIFTCAL_ADMIN_PASSWORD`` or a generated
    password.  Returns the generated password (to be shown once), else None."""
    if not settings.auth_on:
        return None
    with Session(engine) as session:
        if accounts.count_users(session):
            return None
        generated = None
        password = settings.admin_password
        if not password:
            password = generated = secrets.token_urlsafe(15)
        try:
            accounts.create_user(
                session, "admin", "admin", password_hash=hash_password(password), display_name="Administrator"
            )
        except accounts.AlreadyExists:  # another worker process created it at the same moment
            return None
        from calib_store import audit

        audit.append(
            session,
            actor="ShiftCal",
            action="create_user",
            target="/api/users/admin",
            details={
                "role": "admin",
                "first_start": True,
                "password": "generated" if generated else "SHIFTCAL_ADMIN_PASSWORD",
            },
        )
    return generated


def session_lifetime(settings) -> timedelta:
    return timedelta(hours=float(settings.session_hours))


__all__ = [
    "ROLES",
    "ROUTE_ROLES",
    "PUBLIC",
    "Principal",
    "Actor",
    "authorize",
    "authenticate",
    "hash_password",
    "verify_password",
    "ensure_admin",
]
