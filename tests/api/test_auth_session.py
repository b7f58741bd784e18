"""Browser sign-in over HTTP: the session cookie's flags, CSRF refusal, sign-out, login throttling, per-user
rate limits, the first start's admin password, and sign-in off (single user on 127.0.0.1)."""

from __future__ import annotations

import pytest
from argon2 import PasswordHasher
from fastapi.testclient import TestClient
from sqlmodel import Session

from backend.services.auth import hash_password
from calib_store import accounts
from tests.api.conftest import app_client, detail_message

PASSWORD = "correct horse battery"


def _browser(client) -> TestClient:
    """A second, cookie-keeping client on the same running app, over https (the cookie is Secure)."""
    return TestClient(client.app, base_url="https://testserver")


def _user(client, name, role="engineer", password=PASSWORD):
    with Session(client.app.state.engine) as s:
        accounts.create_user(s, name, role, password_hash=hash_password(password))


@pytest.fixture(scope="module")
def client():
    with app_client(login_attempts=3, login_window_s=60, simulations_per_minute=2, max_sim_steps=2000) as c:
        yield c


def test_password_is_stored_as_argon2id(client):
    _user(client, "hash-check")
    with Session(client.app.state.engine) as s:
        stored = accounts.password_hash_of(s, "hash-check")
    assert stored.startswith("$argon2id$") and PASSWORD not in stored
    assert PasswordHasher().verify(stored, PASSWORD)


def test_login_sets_a_secure_httponly_samesite_cookie_and_csrf_guards_writes(client):
    _user(client, "erika")
    b = _browser(client)
    r = b.post("/api/auth/login", json={"name": "erika", "password": PASSWORD})
    assert r.status_code == 200, r.text
    cookie = r.headers["set-cookie"]
    assert cookie.startswith("shiftcal_session=ss_")
    flags = {f.strip().lower() for f in cookie.split(";")}
    assert {"httponly", "secure", "samesite=strict", "path=/"} <= flags
    csrf = r.json()["csrf_token"]
    assert r.json()["name"] == "erika" and r.json()["via"] == "session" and csrf
    assert r.headers["cache-control"] == "no-store"
    # reading needs no CSRF token
    assert b.get("/api/calibrations").status_code == 200
    assert b.get("/api/auth/me").json()["csrf_token"] == csrf
    # a write without the token, or with another one, is refused and changes nothing
    before = b.get("/api/calibrations").json()
    for headers in ({}, {"X-CSRF-Token": "forged"}):
        r = b.post("/api/calibrations", json={"name": "csrf-test"}, headers=headers)
        assert r.status_code == 403 and "CSRF" in detail_message(r)
    assert b.get("/api/calibrations").json() == before
    r = b.post("/api/calibrations", json={"name": "csrf-test"}, headers={"X-CSRF-Token": csrf})
    assert r.status_code == 201 and r.json()["last_author"] == "erika"
    # another session's token does not fit this session
    other = _browser(client)
    other_csrf = other.post("/api/auth/login", json={"name": "erika", "password": PASSWORD}).json()["csrf_token"]
    r = b.post("/api/calibrations", json={"name": "csrf-test-2"}, headers={"X-CSRF-Token": other_csrf})
    assert r.status_code == 403
    # a session cookie is not a bearer token, and over plain http the Secure cookie is not sent at all
    secret = b.cookies.get("shiftcal_session")
    r = client.get("/api/calibrations", headers={"Authorization": f"Bearer {secret}"})
    assert r.status_code == 401


def test_logout_ends_the_session(client):
    _user(client, "leaving")
    b = _browser(client)
    csrf = b.post("/api/auth/login", json={"name": "leaving", "password": PASSWORD}).json()["csrf_token"]
    secret = b.cookies.get("shiftcal_session")
    assert b.post("/api/auth/logout", headers={"X-CSRF-Token": csrf}).status_code == 204
    r = TestClient(client.app, base_url="https://testserver", cookies={"shiftcal_session": secret}).get("/api/auth/me")
    assert r.status_code == 401 and "revoked" in detail_message(r)


def test_wrong_password_and_unknown_user_look_the_same(client):
    _user(client, "known")
    b = _browser(client)
    a = b.post("/api/auth/login", json={"name": "known", "password": "wrong-password"})
    u = b.post("/api/auth/login", json={"name": "unknown-user", "password": "wrong-password"})
    assert a.status_code == u.status_code == 401 and a.json() == u.json()
    assert "set-cookie" not in a.headers


def test_login_is_throttled_with_retry_after(client):
    _user(client, "target")
    b = _browser(client)
    for _ in range(3):
        assert b.post("/api/auth/login", json={"name": "target", "password": "guess-guess"}).status_code == 401
    r = b.post("/api/auth/login", json={"name": "target", "password": "guess-guess"})
    assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1
    # even the right password waits until the window has passed
    r = b.post("/api/auth/login", json={"name": "target", "password": PASSWORD})
    assert r.status_code == 429 and "set-cookie" not in r.headers
    entries = client.get("/api/audit", params={"actor": "target", "action": "login"}).json()
    assert [e["outcome"] for e in entries][:2] == ["denied", "denied"] and "failed" in {e["outcome"] for e in entries}


def test_simulations_are_rate_limited_per_user(client):
    from tests.api.conftest import token_for

    body = {
        "scenario": {
            "title": "short",
            "duration_s": 5,
            "dt_s": 0.01,
            "mass_kg": 14400,
            "grade": {"t_s": [0, 5], "grade_sin": [0, 0]},
            "pedal": {"t_s": [0, 1], "pedal_pct": [0, 50]},
        },
        "noise": False,
    }
    h1 = {"Authorization": f"Bearer {token_for(client.app, 'sim-1', 'viewer')}"}
    h2 = {"Authorization": f"Bearer {token_for(client.app, 'sim-2', 'viewer')}"}
    codes = [client.post("/api/simulations", json=body, headers=h1).status_code for _ in range(3)]
    assert codes[:2] == [201, 201] and codes[2] == 429
    r = client.post("/api/simulations", json=body, headers=h1)
    assert r.status_code == 429 and 1 <= int(r.headers["retry-after"]) <= 60
    assert "rate limit" in detail_message(r)
    # the limit is per user: another user still runs
    assert client.post("/api/simulations", json=body, headers=h2).status_code == 201


def test_first_start_creates_admin_and_prints_its_password_once(capsys):
    with app_client() as c:
        err = capsys.readouterr().err
        assert "created the account 'admin' with the password" in err
        password = err.split("with the password")[1].split()[0]
        b = _browser(c)
        r = b.post("/api/auth/login", json={"name": "admin", "password": password})
        assert r.status_code == 200 and r.json()["role"] == "admin"
        assert c.get("/api/audit/verify").json()["ok"]


def test_first_start_takes_the_admin_password_from_the_setting(capsys):
    with app_client(admin_password="from-the-environment") as c:
        assert "with the password" not in capsys.readouterr().err
        r = _browser(c).post("/api/auth/login", json={"name": "admin", "password": "from-the-environment"})
        assert r.status_code == 200


def test_auth_off_acts_as_the_local_user(monkeypatch):
    with app_client(auth="off", local_user="lab-pc") as c:
        del c.headers["Authorization"]
        me = c.get("/api/auth/me").json()
        assert (me["name"], me["role"], me["via"]) == ("lab-pc", "admin", "local")
        r = c.post("/api/calibrations", json={"name": "local-edit", "author": "someone"})
        assert r.status_code == 201 and r.json()["last_author"] == "lab-pc"
        assert c.post("/api/auth/login", json={"name": "x", "password": "y"}).status_code == 409
        # still no request from another site, and still only the allowed host names
        assert (
            c.post("/api/calibrations", json={"name": "evil"}, headers={"Origin": "http://evil.example"}).status_code
            == 403
        )
        assert c.get("/api/health", headers={"Host": "attacker.example"}).status_code == 400


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::"])
def test_serve_refuses_other_addresses_with_auth_off(monkeypatch, host):
    import backend.main as M
    from backend.settings import get_settings

    monkeypatch.setenv("SHIFTCAL_AUTH", "off")
    get_settings.cache_clear()
    ran = []
    monkeypatch.setattr("uvicorn.run", lambda *a, **k: ran.append(k))
    try:
        with pytest.raises(SystemExit, match="127.0.0.1"):
            M.serve(host=host, port=0)
        M.serve(host="127.0.0.1", port=0)
        assert ran and ran[0]["host"] == "127.0.0.1"
    finally:
        get_settings.cache_clear()


def test_local_user_defaults_to_the_os_user():
    import getpass

    from backend.services.auth import local_user_name
    from backend.settings import Settings

    assert local_user_name(Settings(auth="off")) == getpass.getuser()
    assert local_user_name(Settings(auth="off", local_user="bench-3")) == "bench-3"
