"""OpenID Connect sign-in against a local provider that the test starts on 127.0.0.1: discovery, the
authorization code flow with PKCE, state and nonce, an RS256 ID token checked against the provider's JWKS.

The provider is a small, strict implementation of the provider's side (it checks the client's secret, the
redirect URI and the PKCE verifier, and answers one code once), so that ShiftCal's client side is tested
against real HTTP and real signatures."""

from __future__ import annotations

import base64
import hashlib
import json
import secrets
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlencode, urlsplit

import httpx
import pytest
from fastapi.testclient import TestClient
from joserfc import jwt
from joserfc.jwk import KeySet, RSAKey

from tests.api.conftest import app_client

CLIENT_ID, CLIENT_SECRET = "shiftcal", "provider-secret"


class Provider:
    """The identity provider: one signing key, users by ``sub``, issued codes."""

    def __init__(self):
        self.key = RSAKey.generate_key(2048, parameters={"kid": "k1", "use": "sig", "alg": "RS256"})
        self.rogue_key = RSAKey.generate_key(2048, parameters={"kid": "k1", "alg": "RS256"})
        self.codes: dict[str, dict] = {}
        self.user = {"sub": "u-1001", "preferred_username": "oidc.erika", "name": "Erika Mustermann"}
        self.sign_with_rogue_key = False
        self.nonce_override = None
        self.server = ThreadingHTTPServer(("127.0.0.1", 0), self._handler())
        self.issuer = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def _handler(self):
        provider = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def _json(self, status, body):
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):
                url = urlsplit(self.path)
                q = {k: v[0] for k, v in parse_qs(url.query).items()}
                if url.path == "/.well-known/openid-configuration":
                    return self._json(
                        200,
                        {
                            "issuer": provider.issuer,
                            "authorization_endpoint": provider.issuer + "/authorize",
                            "token_endpoint": provider.issuer + "/token",
                            "jwks_uri": provider.issuer + "/jwks",
                            "response_types_supported": ["code"],
                            "subject_types_supported": ["public"],
                            "id_token_signing_alg_values_supported": ["RS256"],
                            "code_challenge_methods_supported": ["S256"],
                        },
                    )
                if url.path == "/jwks":
                    return self._json(200, KeySet([provider.key]).as_dict(private=False))
                if url.path == "/authorize":
                    if (
                        q.get("client_id") != CLIENT_ID
                        or q.get("response_type") != "code"
                        or q.get("code_challenge_method") != "S256"
                        or "openid" not in q.get("scope", "").split()
                    ):
                        return self._json(400, {"error": "invalid_request"})
                    code = secrets.token_urlsafe(16)
                    provider.codes[code] = {
                        "nonce": q["nonce"],
                        "challenge": q["code_challenge"],
                        "redirect_uri": q["redirect_uri"],
                    }
                    self.send_response(302)
                    self.send_header(
                        "Location", q["redirect_uri"] + "?" + urlencode({"code": code, "state": q["state"]})
                    )
                    self.end_headers()
                    return None
                return self._json(404, {"error": "not_found"})

            def do_POST(self):
                if self.path != "/token":
                    return self._json(404, {"error": "not_found"})
                body = self.rfile.read(int(self.headers.get("Content-Length", 0))).decode()
                form = {k: v[0] for k, v in parse_qs(body).items()}
                auth = self.headers.get("Authorization", "")
                expected = "Basic " + base64.b64encode(f"{CLIENT_ID}:{CLIENT_SECRET}".encode()).decode()
                if auth != expected and (form.get("client_id"), form.get("client_secret")) != (
                    CLIENT_ID,
                    CLIENT_SECRET,
                ):
                    return self._json(401, {"error": "invalid_client"})
                issued = provider.codes.pop(form.get("code", ""), None)  # a code is good once
                if (
                    issued is None
                    or form.get("grant_type") != "authorization_code"
                    or form.get("redirect_uri") != issued["redirect_uri"]
                ):
                    return self._json(400, {"error": "invalid_grant"})
                verifier = form.get("code_verifier", "")
                challenge = base64.urlsafe_b64encode(hashlib.sha256(verifier.encode()).digest()).rstrip(b"=").decode()
                if challenge != issued["challenge"]:
                    return self._json(400, {"error": "invalid_grant", "error_description": "PKCE"})
                now = int(time.time())
                claims = {
                    "iss": provider.issuer,
                    "aud": CLIENT_ID,
                    "iat": now,
                    "exp": now + 300,
                    "nonce": provider.nonce_override or issued["nonce"],
                    **provider.user,
                }
                key = provider.rogue_key if provider.sign_with_rogue_key else provider.key
                id_token = jwt.encode({"alg": "RS256", "kid": "k1"}, claims, key)
                return self._json(
                    200,
                    {
                        "access_token": secrets.token_urlsafe(16),
                        "token_type": "Bearer",
                        "expires_in": 300,
                        "id_token": id_token,
                    },
                )

        return Handler


@pytest.fixture
def provider():
    p = Provider()
    p.thread.start()
    yield p
    p.server.shutdown()
    p.server.server_close()


@pytest.fixture
def app(provider):
    with app_client(
        oidc_issuer=provider.issuer,
        oidc_client_id=CLIENT_ID,
        oidc_client_secret=CLIENT_SECRET,
        oidc_default_role="engineer",
    ) as c:
        yield c


def _sign_in(c) -> tuple[TestClient, httpx.Response]:
    """The browser's round trip: ShiftCal → provider → ShiftCal's callback."""
    b = TestClient(c.app, base_url="https://testserver")
    r = b.get("/api/auth/oidc/login", follow_redirects=False)
    assert r.status_code == 302, r.text
    at_provider = httpx.get(r.headers["location"], follow_redirects=False)
    assert at_provider.status_code == 302, at_provider.text
    back = urlsplit(at_provider.headers["location"])
    assert back.path == "/api/auth/oidc/callback"
    return b, b.get(f"{back.path}?{back.query}", follow_redirects=False)


def test_config_offers_oidc(app):
    assert app.get("/api/auth/config").json() == {"auth": "on", "password_login": True, "oidc": True}


def test_sign_in_creates_the_account_and_a_session(app, provider):
    b, r = _sign_in(app)
    assert r.status_code == 303 and r.headers["location"] == "/"
    assert "shiftcal_session=" in r.headers["set-cookie"] and "HttpOnly" in r.headers["set-cookie"]
    me = b.get("/api/auth/me").json()
    assert (me["name"], me["display_name"], me["role"], me["via"]) == (
        "oidc.erika",
        "Erika Mustermann",
        "engineer",
        "session",
    )
    r = b.post("/api/calibrations", json={"name": "via-oidc"}, headers={"X-CSRF-Token": me["csrf_token"]})
    assert r.status_code == 201 and r.json()["last_author"] == "oidc.erika"
    # the second sign-in finds the same account (bound to issuer|sub, not to the name)
    provider.user["preferred_username"] = "renamed-at-the-provider"
    b2, r = _sign_in(app)
    assert r.status_code == 303 and b2.get("/api/auth/me").json()["name"] == "oidc.erika"
    users = [u for u in app.get("/api/users").json() if u["oidc"]]
    assert [u["name"] for u in users] == ["oidc.erika"] and not users[0]["has_password"]
    login = app.get("/api/audit", params={"action": "login", "actor": "oidc.erika"}).json()[0]
    assert login["details"]["method"] == "oidc" and login["details"]["subject"].endswith("|u-1001")


def test_a_state_is_used_once(app):
    b = TestClient(app.app, base_url="https://testserver")
    r = b.get("/api/auth/oidc/login", follow_redirects=False)
    back = urlsplit(httpx.get(r.headers["location"], follow_redirects=False).headers["location"])
    assert b.get(f"{back.path}?{back.query}", follow_redirects=False).status_code == 303
    r = b.get(f"{back.path}?{back.query}", follow_redirects=False)
    assert r.status_code == 400 and "state" in r.json()["detail"]
    r = b.get("/api/auth/oidc/callback", params={"code": "x", "state": "made-up"}, follow_redirects=False)
    assert r.status_code == 400


def test_id_token_signed_by_another_key_is_refused(app, provider):
    provider.sign_with_rogue_key = True
    b, r = _sign_in(app)
    assert r.status_code == 401 and "did not verify" in r.json()["detail"]
    assert "set-cookie" not in r.headers
    assert b.get("/api/auth/me").status_code == 401


def test_id_token_with_another_nonce_is_refused(app, provider):
    provider.nonce_override = "replayed-nonce"
    _, r = _sign_in(app)
    assert r.status_code == 401 and "nonce" in r.json()["detail"]


def test_a_local_account_is_not_taken_over(app, provider):
    provider.user["preferred_username"] = "ann"  # the fixture's local admin
    _, r = _sign_in(app)
    assert r.status_code == 409 and "exists" in r.json()["detail"]


def test_provider_refusal_is_reported(app):
    r = TestClient(app.app, base_url="https://testserver").get(
        "/api/auth/oidc/callback", params={"error": "access_denied"}, follow_redirects=False
    )
    assert r.status_code == 400 and "access_denied" in r.json()["detail"]


def test_without_configuration_oidc_is_404():
    with app_client() as c:
        assert c.get("/api/auth/config").json()["oidc"] is False
        assert c.get("/api/auth/oidc/login", follow_redirects=False).status_code == 404
