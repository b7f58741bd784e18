"""The error answers of the routes that used to map errors themselves, word for word.

Before, these routers caught ``NotFound``, ``AlreadyExists``, ``InvalidAccount`` and a full queue and raised
``HTTPException``; now the services and the store raise domain errors and only the one table
(``backend.app.errors.STATUS_OF``) gives the status.  Each answer here — status, the whole body, and
``Retry-After`` where it is sent — is the one the old code gave (this file passes on both).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.api.conftest import app_client, post_run, token_for


@pytest.fixture(scope="module")
def c() -> Iterator:
    with app_client() as client:
        yield client


@pytest.fixture(scope="module")
def run(c) -> int:
    return post_run(c, noise=False)["id"]


def _bearer(c, name: str, role: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token_for(c.app, name, role)}"}


def _answer(r) -> tuple[int, dict]:
    return r.status_code, r.json()


def test_accounts(c):
    assert c.post("/api/users", json={"name": "dup", "role": "viewer"}).status_code == 201
    assert _answer(c.post("/api/users", json={"name": "dup"})) == (409, {"detail": "user 'dup' already exists"})
    assert _answer(c.patch("/api/users/nobody", json={"role": "viewer"})) == (
        404,
        {"detail": "user 'nobody' not found"},
    )
    assert _answer(c.patch("/api/users/ann", json={"role": "viewer"})) == (
        409,
        {"detail": "you cannot demote or disable your own account; another administrator can"},
    )


def test_deleting_calibrations(c):
    assert _answer(c.delete("/api/calibrations/nowhere")) == (404, {"detail": "calibration 'nowhere' not found"})
    assert c.post("/api/calibrations", json={"name": "kept"}).status_code == 201
    assert c.post("/api/calibrations/kept/versions/1/release").status_code == 200
    assert _answer(c.delete("/api/calibrations/kept")) == (
        422,
        {"detail": "reason: 'kept' has released versions (reference v1); deleting it needs a reason"},
    )


def test_tokens(c):
    assert _answer(c.post("/api/auth/tokens", json={"expires_days": 400})) == (
        422,
        {"detail": "expires_days: at most 365 days (SHIFTCAL_TOKEN_MAX_DAYS)"},
    )
    viewer = _bearer(c, "vic", "viewer")
    assert _answer(c.post("/api/auth/tokens", json={"scope": "admin"}, headers=viewer)) == (
        422,
        {"detail": "scope: 'admin' exceeds the role you act with ('viewer')"},
    )
    assert _answer(c.delete("/api/auth/tokens/999999")) == (404, {"detail": "token 999999 not found"})


def test_revoking_a_session_by_the_token_route_is_404_and_revokes_nothing(c):
    """``DELETE /api/auth/tokens/{id}`` with the id of one's own browser session: 404 as before, and (new)
    the session is not revoked on the way (the store is asked for an API token only)."""
    assert c.post("/api/users", json={"name": "sam", "role": "viewer", "password": "a long passphrase"})
    login = c.post("/api/auth/login", json={"name": "sam", "password": "a long passphrase"})
    assert login.status_code == 200
    cookie = login.cookies.get("shiftcal_session") or c.cookies.get("shiftcal_session")
    c.cookies.clear()
    sam = _bearer(c, "sam", "viewer")
    session_ids = [t["id"] for t in c.get("/api/auth/tokens", headers=sam).json()]  # API tokens only
    from sqlmodel import Session

    from calib_store import accounts

    with Session(c.app.state.engine) as s:
        user = accounts.get_user(s, "sam")
        (session_token,) = accounts.list_tokens(s, user, kind="session")
    assert session_token.id not in session_ids
    r = c.delete(f"/api/auth/tokens/{session_token.id}", headers=sam)
    assert _answer(r) == (404, {"detail": f"token {session_token.id} not found"})
    c.cookies.set("shiftcal_session", cookie)
    try:
        me = c.get("/api/auth/me", headers={"Authorization": ""})
    finally:
        c.cookies.clear()
    assert me.status_code == 200 and me.json()["via"] == "session" and me.json()["name"] == "sam", me.text


def test_oidc_not_configured(c):
    login = c.get("/api/auth/oidc/login", follow_redirects=False)
    assert _answer(login) == (
        404,
        {"detail": "OpenID Connect sign-in is not configured (SHIFTCAL_OIDC_ISSUER, _CLIENT_ID, _CLIENT_SECRET)"},
    )
    callback = c.get("/api/auth/oidc/callback", params={"code": "x", "state": "y"}, follow_redirects=False)
    assert _answer(callback) == (404, {"detail": "OpenID Connect sign-in is not configured"})


def test_oidc_callback_refused():
    """With OpenID Connect configured, the callback's own checks come before any request to the provider."""
    oidc = {"oidc_issuer": "https://idp.invalid", "oidc_client_id": "shiftcal", "oidc_client_secret": "s3cret"}
    with app_client(**oidc) as c:
        r = c.get("/api/auth/oidc/callback", params={"error": "access_denied"}, follow_redirects=False)
        assert _answer(r) == (400, {"detail": "the identity provider refused the sign-in: access_denied"})
        r = c.get("/api/auth/oidc/callback", params={"code": "x"}, follow_redirects=False)
        assert _answer(r) == (400, {"detail": "code and state are required"})


def test_sign_in_off():
    with app_client(auth="off") as c:
        r = c.post("/api/auth/login", json={"name": "ann", "password": "whatever"})
        assert _answer(r) == (
            409,
            {"detail": "sign-in is off (SHIFTCAL_AUTH=off): every request acts as the local user"},
        )
        r = c.get("/api/auth/tokens")
        assert _answer(r) == (409, {"detail": "with sign-in off there are no personal tokens"})


def test_sweeps_and_runs(c, run):
    assert _answer(c.get("/api/sweeps/424242")) == (404, {"detail": "unknown sweep 424242"})
    assert _answer(c.get("/api/sweeps/424242/events")) == (404, {"detail": "unknown sweep 424242"})
    r = c.get(f"/api/simulations/{run}/trace", params={"columns": "speed_kmh,nope"})
    assert r.status_code == 422
    assert r.json()["detail"].startswith("columns: unknown column(s) ['nope']; available: ['t_s', ")


@pytest.mark.parametrize(
    ("runs", "message"),
    [
        ("1,x", "runs: 'x' is not a run id (expected e.g. runs=1,2)"),
        ("0", "runs: 0 is not a valid run id"),
        (",", "runs: give at least one run id, e.g. runs=1,2"),
        (",".join(str(i) for i in range(1, 30)), "runs: at most 8 runs can be compared, got 29"),
    ],
)
def test_comparison_run_lists(c, runs, message):
    assert _answer(c.get("/api/comparisons", params={"runs": runs})) == (422, {"detail": message})


def test_comparison_columns(c, run):
    r = c.get("/api/comparisons", params={"runs": f"{run}", "columns": "nope"})
    assert _answer(r) == (422, {"detail": "columns: no run has column(s) ['nope']"})
