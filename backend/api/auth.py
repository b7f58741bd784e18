"""``/api/auth``: password sign-in and sign-out, OpenID Connect sign-in, the caller, personal API tokens.

The browser signs in with ``POST /api/auth/login`` and gets an HttpOnly, Secure, SameSite=Strict session
cookie plus a CSRF token (in the answer and from ``GET /api/auth/me``) that every state-changing request
of that session must send as ``X-CSRF-Token``.  Scripts use personal API tokens
(``Authorization: Bearer sc_...``), which need no CSRF token.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, RedirectResponse, Response
from pydantic import BaseModel, ConfigDict, Field
from sqlmodel import Session

from backend.api.deps import SessionDep
from backend.api.paths import TokenId
from backend.services import auth as A
from backend.services import oidc
from backend.services.errors import BadRequest, Conflicting, InvalidRequest, UnknownResource
from backend.services.schemas import NotBool
from calib_store import accounts, audit
from calib_store.accounts import Role

router = APIRouter(prefix="/auth", tags=["auth"])


class LoginBody(BaseModel):
    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"name": "j.doe", "password": "correct horse"}]}
    )

    name: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=1024)


class Me(BaseModel):
    """The signed-in caller."""

    name: str
    display_name: str = ""
    role: Role
    user_role: Role
    via: A.Via
    csrf_token: str | None = None
    expires_at: datetime | None = None
    auth: Literal["on", "off"]


class AuthConfig(BaseModel):
    auth: Literal["on", "off"]
    password_login: bool
    oidc: bool


class TokenInfo(BaseModel):
    id: int
    prefix: str
    label: str
    scope: Role
    created_at: datetime
    expires_at: datetime
    last_used_at: datetime | None
    revoked_at: datetime | None
    active: bool


class NewToken(TokenInfo):
    token: str = Field(description="the token itself: shown once, only its hash is stored")


class CreateToken(BaseModel):
    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"examples": [{"label": "CI", "scope": "viewer", "expires_days": 90}]}
    )

    label: str = Field("", max_length=200)
    scope: Role | None = Field(None, description="role cap of the token (default: your role)")
    expires_days: Annotated[int, NotBool] = Field(
        90, ge=1, le=3650, description="lifetime in days (at most SHIFTCAL_TOKEN_MAX_DAYS)"
    )


def _client(request: Request) -> str:
    return request.client.host if request.client else ""


def _me(p: A.Principal, settings) -> Me:
    return Me(
        name=p.name,
        display_name=p.display_name,
        role=p.role,
        user_role=p.user_role,
        via=p.via,
        csrf_token=p.csrf_token,
        expires_at=p.expires_at,
        auth=settings.auth,
    )


def _token_info(t: accounts.Token) -> dict:
    return {
        "id": t.id,
        "prefix": t.prefix,
        "label": t.label,
        "scope": t.scope,
        "created_at": t.created_at,
        "expires_at": t.expires_at,
        "last_used_at": t.last_used_at,
        "revoked_at": t.revoked_at,
        "active": t.active,
    }


def set_session_cookie(response, secret: str, settings) -> None:
    response.set_cookie(
        A.SESSION_COOKIE,
        secret,
        max_age=int(A.session_lifetime(settings).total_seconds()),
        httponly=True,
        secure=settings.cookie_secure,
        samesite="strict",
        path="/",
    )


@router.get("/config", operation_id="auth_config", response_model=AuthConfig, summary="How to sign in")
def auth_config(request: Request):
    """Whether sign-in is on, and which methods the server offers."""
    s = A._settings(request)
    return AuthConfig(auth=s.auth, password_login=s.auth_on, oidc=s.auth_on and s.oidc_enabled)


@router.post(
    "/login",
    operation_id="login",
    response_model=Me,
    summary="Sign in with name and password",
    responses={
        401: {"description": "wrong name or password"},
        429: {"description": "too many failed attempts (see Retry-After)"},
    },
)
def login(request: Request, body: LoginBody, session: SessionDep):
    """Check the password and start a browser session (cookie ``shiftcal_session``).  After
    ``SHIFTCAL_LOGIN_ATTEMPTS`` failures within ``SHIFTCAL_LOGIN_WINDOW_S`` for the account (or four times
    as many from one client address), further attempts get 429 until the window has passed."""
    s = A._settings(request)
    if not s.auth_on:
        raise Conflicting("sign-in is off (SHIFTCAL_AUTH=off): every request acts as the local user")
    throttle = A.throttle_of(request.app)
    client = _client(request)
    # per account, and (4 times as many, an office shares one address) per client address
    keys = [(f"login:user:{body.name.lower()}", s.login_attempts), (f"login:client:{client}", 4 * s.login_attempts)]
    for key, amount in keys:
        wait = throttle.blocked(key, amount, s.login_window_s)
        if wait is not None:
            audit.append(
                session,
                actor=body.name,
                action="login",
                outcome="denied",
                client=client,
                details={"reason": "throttled"},
            )
            raise A.too_many(f"too many failed sign-ins; retry in {int(wait + 0.999)} s", wait)
    user = accounts.find_user(session, body.name)
    ok = A.verify_password(accounts.password_hash_of(session, body.name), body.password)
    if not ok or user is None or user.disabled:
        for key, amount in keys:
            throttle.hit(key, amount, s.login_window_s)
        audit.append(
            session,
            actor=body.name,
            action="login",
            outcome="failed",
            client=client,
            details={"reason": "disabled" if ok and user and user.disabled else "wrong name or password"},
        )
        raise A.unauthorized("wrong name or password" if not (ok and user) else f"account {body.name!r} is disabled")
    throttle.reset(keys[0][0], keys[0][1], s.login_window_s)
    secret, token = accounts.issue_token(
        session, user, kind="session", lifetime=A.session_lifetime(s), label=request.headers.get("user-agent", "")[:200]
    )
    audit.append(
        session,
        actor=user.name,
        role=user.role,
        action="login",
        client=client,
        details={"method": "password", "session": token.id},
    )
    p = A.Principal(
        name=user.name,
        role=user.role,
        user_role=user.role,
        via="session",
        token_id=token.id,
        csrf_token=token.csrf_token,
        display_name=user.display_name,
        expires_at=token.expires_at,
    )
    response = JSONResponse(_me(p, s).model_dump(mode="json"), headers={"Cache-Control": "no-store"})
    set_session_cookie(response, secret, s)
    return response


@router.post("/logout", operation_id="logout", status_code=204, summary="Sign out (end this session)")
def logout(request: Request, principal: A.Actor, session: SessionDep):
    """End the browser session of this request (its cookie is cleared); an API token is not touched
    (revoke it with ``DELETE /api/auth/tokens/{id}``)."""
    if principal.via == "session" and principal.token_id is not None:
        accounts.revoke_token(session, principal.token_id)
    response = Response(status_code=204)
    response.delete_cookie(
        A.SESSION_COOKIE, path="/", secure=A._settings(request).cookie_secure, httponly=True, samesite="strict"
    )
    return response


@router.get("/me", operation_id="whoami", response_model=Me, summary="The signed-in caller")
def whoami(request: Request, principal: A.Actor):
    """Name, role and, for a browser session, the CSRF token its writes must send."""
    return JSONResponse(
        _me(principal, A._settings(request)).model_dump(mode="json"), headers={"Cache-Control": "no-store"}
    )


def _user_of(session: Session, principal: A.Principal) -> accounts.User:
    user = accounts.find_user(session, principal.name)
    if user is None:  # the local user of SHIFTCAL_AUTH=off has no account
        raise Conflicting("with sign-in off there are no personal tokens")
    return user


@router.get("/tokens", operation_id="list_tokens", response_model=list[TokenInfo], summary="Your API tokens")
def list_tokens(principal: A.Actor, session: SessionDep):
    """Your personal API tokens, newest first, with scope, expiry, last use and revocation."""
    return [_token_info(t) for t in accounts.list_tokens(session, _user_of(session, principal))]


@router.post(
    "/tokens",
    operation_id="create_token",
    response_model=NewToken,
    status_code=201,
    summary="Create a personal API token",
)
def create_token(request: Request, body: CreateToken, principal: A.Actor, session: SessionDep):
    """A new token (shown once in ``token``) with a scope (role cap, at most your role) and an expiry."""
    s = A._settings(request)
    if body.expires_days > s.token_max_days:
        raise InvalidRequest(f"expires_days: at most {s.token_max_days} days (SHIFTCAL_TOKEN_MAX_DAYS)")
    user = _user_of(session, principal)
    scope = body.scope or principal.role
    if accounts.role_rank(scope) > accounts.role_rank(principal.role):
        raise InvalidRequest(f"scope: {scope!r} exceeds the role you act with ({principal.role!r})")
    secret, token = accounts.issue_token(
        session, user, kind="api", scope=scope, lifetime=timedelta(days=body.expires_days), label=body.label
    )
    return JSONResponse(
        NewToken(token=secret, **_token_info(token)).model_dump(mode="json"),
        status_code=201,
        headers={"Cache-Control": "no-store"},
    )


@router.delete(
    "/tokens/{token_id}",
    operation_id="revoke_token",
    response_model=TokenInfo,
    summary="Revoke one of your API tokens",
    responses={404: {"description": "no such token of yours"}},
)
def revoke_token(token_id: TokenId, principal: A.Actor, session: SessionDep):
    """Revoke the token at once: requests with it get 401 from now on."""
    user = _user_of(session, principal)
    return _token_info(accounts.revoke_token(session, token_id, user=user, kind="api"))


# --------------------------------------------------------------------------------- OpenID Connect


@router.get(
    "/oidc/login",
    operation_id="oidc_login",
    summary="Sign in through the OpenID Connect provider",
    response_class=RedirectResponse,
    status_code=302,
    responses={
        302: {"description": "to the provider's authorization endpoint"},
        404: {"description": "OpenID Connect is not configured"},
    },
)
async def oidc_login(request: Request):
    """Redirect to the provider (authorization code flow with PKCE, state and nonce)."""
    s = A._settings(request)
    if not (s.auth_on and s.oidc_enabled):
        raise UnknownResource(
            "OpenID Connect sign-in is not configured (SHIFTCAL_OIDC_ISSUER, _CLIENT_ID, _CLIENT_SECRET)"
        )
    url = await run_in_threadpool(oidc.authorization_url, request, s)
    return RedirectResponse(url, status_code=302)


@router.get(
    "/oidc/callback",
    operation_id="oidc_callback",
    summary="Return from the OpenID Connect provider",
    response_class=RedirectResponse,
    status_code=303,
    responses={
        303: {"description": "signed in: to the dashboard"},
        400: {"description": "unknown or expired state, or the provider refused"},
        401: {"description": "the ID token did not verify"},
        404: {"description": "OpenID Connect sign-in is not configured"},
    },
)
async def oidc_callback(
    request: Request,
    code: Annotated[str | None, Query(max_length=4096)] = None,
    state: Annotated[str | None, Query(max_length=512)] = None,
    error: Annotated[str | None, Query(max_length=200)] = None,
):
    """Exchange the code, verify the ID token (signature, issuer, audience, expiry, nonce), find or create
    the account and start a browser session."""
    s = A._settings(request)
    if not (s.auth_on and s.oidc_enabled):
        raise UnknownResource("OpenID Connect sign-in is not configured")
    if error:
        raise BadRequest(f"the identity provider refused the sign-in: {error}")
    if not code or not state:
        raise BadRequest("code and state are required")
    user = await run_in_threadpool(oidc.complete, request, s, code, state)
    with Session(request.app.state.engine) as session:
        secret, token = accounts.issue_token(
            session,
            user,
            kind="session",
            lifetime=A.session_lifetime(s),
            label=request.headers.get("user-agent", "")[:200],
        )
        audit.append(
            session,
            actor=user.name,
            role=user.role,
            action="login",
            client=_client(request),
            details={"method": "oidc", "session": token.id, "subject": user.oidc_subject},
        )
    response = RedirectResponse("/", status_code=303)
    set_session_cookie(response, secret, s)
    return response
