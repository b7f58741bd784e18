"""OpenID Connect sign-in (authorization code flow with PKCE) with Authlib; ID tokens verified with joserfc.

Configured by ``SHIFTCAL_OIDC_ISSUER``, ``_CLIENT_ID``, ``_CLIENT_SECRET`` (and optionally
``_REDIRECT_URL``, ``_DEFAULT_ROLE``, ``_USERNAME_CLAIM``).  The provider's metadata comes from
``<issuer>/.well-known/openid-configuration``.  An account is bound to the provider's ``iss|sub``; at its
first sign-in it is created with the default role, named by the username claim.  A local account of the
same name is never taken over: that sign-in is refused until an administrator resolves it.
"""

from __future__ import annotations

import threading
import time
import warnings

import authlib.deprecate  # noqa: F401 - installs its "always" filter first, so the "ignore" below wins
import httpx
from fastapi import Request
from joserfc import jwt
from joserfc.errors import JoseError
from joserfc.jwk import KeySet
from sqlmodel import Session

from backend.services.errors import BadRequest, Conflicting, InvalidRequest, Unauthenticated, UpstreamFailed
from calib_store import accounts

# Authlib 1.9 warns at import that it falls back to httpx (it prefers httpx2); httpx is what it is tested with
with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from authlib.common.security import generate_token
    from authlib.integrations.httpx_client import OAuth2Client

_META: dict[str, tuple[float, dict]] = {}
_JWKS: dict[str, tuple[float, KeySet]] = {}
_LOCK = threading.Lock()
CACHE_S = 300.0


def _get_json(url: str) -> dict:
    try:
        r = httpx.get(url, timeout=10)
        r.raise_for_status()
        return r.json()
    except (httpx.HTTPError, ValueError) as exc:
        raise UpstreamFailed(f"the identity provider did not answer {url}: {type(exc).__name__}") from exc


def metadata(issuer: str) -> dict:
    """The provider's discovery document (cached for 5 minutes)."""
    with _LOCK:
        hit = _META.get(issuer)
        if hit and time.monotonic() - hit[0] < CACHE_S:
            return hit[1]
    meta = _get_json(issuer.rstrip("/") + "/.well-known/openid-configuration")
    for key in ("authorization_endpoint", "token_endpoint", "jwks_uri"):
        if key not in meta:
            raise UpstreamFailed(f"the identity provider's metadata lacks {key}")
    if meta.get("issuer", "").rstrip("/") != issuer.rstrip("/"):
        raise UpstreamFailed("the identity provider's metadata names another issuer")
    with _LOCK:
        _META[issuer] = (time.monotonic(), meta)
    return meta


def _keys(jwks_uri: str, *, refresh: bool = False) -> KeySet:
    with _LOCK:
        hit = _JWKS.get(jwks_uri)
        if hit and not refresh and time.monotonic() - hit[0] < CACHE_S:
            return hit[1]
    ks = KeySet.import_key_set(_get_json(jwks_uri))
    with _LOCK:
        _JWKS[jwks_uri] = (time.monotonic(), ks)
    return ks


def redirect_uri(request: Request, settings) -> str:
    return settings.oidc_redirect_url or str(request.url_for("oidc_callback"))


def _client(request: Request, settings) -> OAuth2Client:
    return OAuth2Client(
        client_id=settings.oidc_client_id,
        client_secret=settings.oidc_client_secret,
        scope="openid profile email",
        redirect_uri=redirect_uri(request, settings),
        code_challenge_method="S256",
        timeout=10,
    )


def authorization_url(request: Request, settings) -> str:
    """A new login: state, nonce and PKCE verifier stored; the provider URL to send the browser to."""
    meta = metadata(settings.oidc_issuer)
    state, nonce, verifier = generate_token(32), generate_token(32), generate_token(48)
    with Session(request.app.state.engine) as session:
        accounts.purge_expired_sessions(session)
        accounts.save_oidc_state(session, state, nonce, verifier)
    with _client(request, settings) as client:
        url, _ = client.create_authorization_url(
            meta["authorization_endpoint"], state=state, nonce=nonce, code_verifier=verifier
        )
    return url


def verify_id_token(id_token: str, settings, meta: dict, nonce: str) -> dict:
    """The ID token's claims after checking signature (provider's JWKS), ``iss``, ``aud``, ``exp`` and
    ``nonce``; 401 naming what failed."""
    algs = meta.get("id_token_signing_alg_values_supported") or ["RS256"]
    try:
        try:
            tok = jwt.decode(id_token, _keys(meta["jwks_uri"]), algorithms=algs)
        except JoseError:
            tok = jwt.decode(id_token, _keys(meta["jwks_uri"], refresh=True), algorithms=algs)  # keys rotated
        claims = jwt.JWTClaimsRegistry(
            iss={"essential": True, "value": meta["issuer"]},
            aud={"essential": True, "value": settings.oidc_client_id},
            sub={"essential": True},
            exp={"essential": True},
            nonce={"essential": True, "value": nonce},
            leeway=60,
        )
        claims.validate(tok.claims)
    except (JoseError, ValueError) as exc:
        raise Unauthenticated(f"the ID token did not verify: {type(exc).__name__}: {exc}") from exc
    return tok.claims


def complete(request: Request, settings, code: str, state: str) -> accounts.User:
    """Finish a login: exchange the code, verify the ID token, find or create the account."""
    with Session(request.app.state.engine) as session:
        pending = accounts.pop_oidc_state(session, state)
    if pending is None:
        raise BadRequest("unknown or expired sign-in state: start the sign-in again")
    nonce, verifier = pending
    meta = metadata(settings.oidc_issuer)
    try:
        with _client(request, settings) as client:
            token = client.fetch_token(
                meta["token_endpoint"], code=code, code_verifier=verifier, grant_type="authorization_code"
            )
    except Exception as exc:  # noqa: BLE001 - authlib raises OAuthError and httpx errors
        raise BadRequest(f"the identity provider refused the code: {type(exc).__name__}") from exc
    if "id_token" not in token:
        raise BadRequest("the identity provider sent no ID token")
    claims = verify_id_token(token["id_token"], settings, meta, nonce)
    subject = f"{claims['iss']}|{claims['sub']}"
    with Session(request.app.state.engine) as session:
        user = accounts.user_by_subject(session, subject)
        if user is None:
            name = str(claims.get(settings.oidc_username_claim) or claims.get("email") or claims["sub"])[:64]
            if accounts.find_user(session, name) is not None:
                raise Conflicting(
                    f"an account named {name!r} exists already; an administrator must "
                    "rename it before it can sign in through the identity provider"
                )
            try:
                user = accounts.create_user(
                    session,
                    name,
                    settings.oidc_default_role,
                    oidc_subject=subject,
                    display_name=str(claims.get("name") or "")[:200],
                )
            except accounts.InvalidAccount as exc:
                raise InvalidRequest(f"cannot make an account from the ID token: {exc}") from exc
        if user.disabled:
            raise Unauthenticated(f"account {user.name!r} is disabled")
    return user
