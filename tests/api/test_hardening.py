"""A hardened server: security headers and a script-only-from-self CSP, a Host allow-list (no DNS
rebinding), an Origin check on every state-changing request, errors without paths or stack traces, uploads
checked before parsing, and an XML parser that neither expands entities nor reads external ones."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from lxml import html as lxml_html

from tests.api.conftest import app_client, detail_message

FRONTEND = Path(__file__).resolve().parents[2] / "frontend"


@pytest.fixture(scope="module")
def client():
    with app_client(allowed_origins=["https://cal.example.com"]) as c:
        assert c.post("/api/calibrations", json={"name": "hard"}).status_code == 201
        yield c


def _csp(r) -> dict[str, list[str]]:
    out = {}
    for part in r.headers["content-security-policy"].split(";"):
        name, *values = part.split()
        out[name] = values
    return out


@pytest.mark.parametrize("path", ["/", "/api/health", "/static/js/main.js", "/api/calibrations", "/api/nope"])
def test_security_headers_on_every_response(client, path):
    r = client.get(path)
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["x-frame-options"] == "DENY"
    csp = _csp(r)
    assert csp["frame-ancestors"] == ["'none'"]
    assert csp["script-src"] == ["'self'"], "only the app's own scripts: no inline, no eval, no other host"
    assert csp["object-src"] == ["'none'"] and csp["base-uri"] == ["'none'"]
    assert csp["default-src"] == ["'self'"] and csp["connect-src"] == ["'self'"]


def test_the_dashboard_has_no_inline_script():
    """index.html loads only same-origin module scripts; no inline script or event-handler attribute."""
    doc = lxml_html.fromstring((FRONTEND / "index.html").read_bytes())
    scripts = doc.xpath("//script")
    assert scripts and all(s.get("src", "").startswith("/static/") and not (s.text or "").strip() for s in scripts)
    handlers = [(el.tag, a) for el in doc.iter() if isinstance(el.tag, str) for a in el.attrib if a.startswith("on")]
    assert not handlers
    assert not doc.xpath("//*[@style]") and not doc.xpath("//style")
    for js in FRONTEND.rglob("*.js"):  # nor do the modules build script from strings
        src = js.read_text(encoding="utf-8")
        assert not re.search(r"\beval\(|new Function\(|innerHTML\s*=", src), js


def test_api_docs_pages_allow_only_their_own_inline_script(client):
    r = client.get("/docs")
    assert r.status_code == 200
    script_src = _csp(r)["script-src"]
    assert "'unsafe-inline'" not in script_src and any(s.startswith("'sha256-") for s in script_src)


@pytest.mark.parametrize("method, path", [("GET", "/"), ("GET", "/api/calibrations"), ("POST", "/api/calibrations")])
def test_unknown_host_is_refused(client, method, path):
    """DNS rebinding: a page on attacker.example that resolves to this server gets nothing."""
    r = client.request(method, path, headers={"Host": "attacker.example"}, json={"name": "x"})
    assert r.status_code == 400
    assert client.get("/api/calibrations/x").status_code == 404


def test_allowed_hosts_setting():
    with app_client(allowed_hosts=["cal.example.com", "*.lab.example"]) as c:
        assert c.get("/api/health", headers={"Host": "cal.example.com"}).status_code == 200
        assert c.get("/api/health", headers={"Host": "bench-3.lab.example:8000"}).status_code == 200
        assert c.get("/api/health", headers={"Host": "127.0.0.1"}).status_code == 400


def test_state_changing_requests_from_another_origin_are_refused(client):
    """Today's two attacks (a multipart import and a release from a foreign origin) fail; nothing is written."""
    before = client.get("/api/calibrations/hard/versions").json()
    dump = client.get("/api/calibrations/hard/versions/1/export", params={"format": "json"}).content
    evil = {"Origin": "http://evil.example"}
    r = client.post("/api/calibrations/hard/import", files={"file": ("x.json", dump)}, headers=evil)
    assert r.status_code == 403 and "evil.example" in detail_message(r)
    r = client.post("/api/calibrations/hard/versions/1/release", headers=evil)
    assert r.status_code == 403
    r = client.post("/api/calibrations/hard/versions/1/release", headers={"Origin": "null"})
    assert r.status_code == 403
    r = client.post("/api/calibrations/hard/versions/1/release", headers={"Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 403
    assert client.get("/api/calibrations/hard/versions").json() == before
    refused = client.get("/api/audit", params={"action": "POST /api/calibrations/hard/import"}).json()
    assert refused and refused[0]["outcome"] == "denied" and refused[0]["details"]["origin"] == "http://evil.example"
    # the server's own origin, and a configured one, may write; reading from anywhere is harmless
    own = client.post(
        "/api/calibrations/hard/import", files={"file": ("x.json", dump)}, headers={"Origin": "http://testserver"}
    )
    # past the Origin check: the store answers (the file equals the head, so it is the NoChange 422)
    assert own.status_code == 422 and "changes nothing" in own.text, own.text
    other = client.post(
        "/api/calibrations", json={"name": "from-portal"}, headers={"Origin": "https://cal.example.com"}
    )
    assert other.status_code == 201
    assert client.get("/api/calibrations", headers=evil).status_code == 200


def test_login_from_another_origin_is_refused(client):
    r = client.post(
        "/api/auth/login", json={"name": "ann", "password": "whatever-1"}, headers={"Origin": "http://evil.example"}
    )
    assert r.status_code == 403


def test_errors_never_leak_paths_or_stack_traces(client, monkeypatch):
    import backend.services.scenarios as scen

    def boom(_s):
        raise RuntimeError("cannot open /srv/shiftcal/secret/config.py at line 12")

    monkeypatch.setattr(scen, "info", boom)
    from fastapi.testclient import TestClient

    r = TestClient(client.app, raise_server_exceptions=False, headers=client.headers).get("/api/scenarios")
    assert r.status_code == 500
    body = r.text
    assert "internal error (reference" in body
    for leak in ("/srv", "secret", "Traceback", "RuntimeError", ".py", "line 12"):
        assert leak not in body
    # the error pages of the framework name no files either
    for r in (client.get("/api/nope"), client.get("/static/nope.js"), client.get("/api/calibrations/x/versions/0")):
        assert r.status_code in (404, 422) and "/work" not in r.text and str(FRONTEND) not in r.text


def test_unready_database_does_not_leak_its_location(client):
    from sqlalchemy.exc import OperationalError

    class Broken:
        def connect(self):
            raise OperationalError("unable to open /var/lib/shiftcal/db.sqlite3", None, Exception("x"))

    # swapped by hand, not with monkeypatch: Starlette's State keeps attributes in a dict of its own, and
    # pytest 9.2's monkeypatch, not finding them in the instance's __dict__, deletes the engine on undo
    engine = client.app.state.engine
    client.app.state.engine = Broken()
    try:
        r = client.get("/api/health")
    finally:
        client.app.state.engine = engine
    assert r.status_code == 503 and "/var/lib" not in r.text and "OperationalError" in r.json()["database"]


@pytest.mark.parametrize(
    "name, content, status, words",
    [
        ("x.exe", b"MZ\x90\x00", 415, "only"),
        ("notes.txt", b"KONSERVIERUNG_FORMAT 2.0", 415, "only"),
        ("x.dcm", b"KONSERVIERUNG_FORMAT 2.0\n\x00\x01\x02", 422, "binary"),
        ("x.cdfx", b"KONSERVIERUNG_FORMAT 2.0", 422, "not XML"),
        ("x.json", b"<xml/>", 422, "not JSON"),
        ("x.dcm", b"   \n ", 422, "empty"),
    ],
)
def test_uploads_are_checked_before_parsing(client, name, content, status, words):
    before = client.get("/api/calibrations/hard").json()["head_version"]
    r = client.post("/api/calibrations/hard/import", files={"file": (name, content)})
    assert r.status_code == status and words in detail_message(r) and name in detail_message(r)
    assert client.get("/api/calibrations/hard").json()["head_version"] == before


def test_upload_over_the_limit_is_413_before_parsing():
    with app_client(max_upload_bytes=4096) as c:
        assert c.post("/api/calibrations", json={"name": "big"}).status_code == 201
        r = c.post("/api/calibrations/big/import", files={"file": ("x.dcm", b"*" * 5000)})
        assert r.status_code == 413
        assert c.get("/api/calibrations/big").json()["head_version"] == 1


def _cdfx_with_doctype(client, doctype: str, entity_ref: str) -> bytes:
    """A real CDFX export of calibration ``hard`` with a DOCTYPE and an entity reference in a LONG-NAME."""
    xml = client.get("/api/calibrations/hard/versions/1/export", params={"format": "cdfx"}).content.decode()
    xml = re.sub(r"^<\?xml[^>]*>\s*", "", xml)
    xml = re.sub(r"<!DOCTYPE[^>]*>\s*", "", xml)
    xml = xml.replace("<LONG-NAME>", f"<LONG-NAME>{entity_ref}", 1)
    return f'<?xml version="1.0" encoding="UTF-8"?>\n{doctype}\n{xml}'.encode()


LAUGHS = (
    '<!DOCTYPE MSRSW [<!ENTITY lol "lol">'
    + "".join(f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">' for i in range(1, 10))
    + "]>"
)


def test_entity_expansion_bomb_is_not_expanded(client):
    content = _cdfx_with_doctype(client, LAUGHS, "&lol9;")
    t0 = time.perf_counter()
    r = client.post("/api/calibrations/hard/import", files={"file": ("bomb.cdfx", content)})
    elapsed = time.perf_counter() - t0
    assert r.status_code in (201, 422), r.text
    assert elapsed < 10
    assert "lollollol" not in r.text
    if r.status_code == 201:
        n = r.json()["version"]["number"]
        stored = client.get(f"/api/calibrations/hard/versions/{n}").text
        assert "lollollol" not in stored


def test_external_entity_is_not_read(client, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET-CONTENT")
    content = _cdfx_with_doctype(client, f'<!DOCTYPE MSRSW [<!ENTITY xxe SYSTEM "file://{secret}">]>', "&xxe;")
    r = client.post("/api/calibrations/hard/import", files={"file": ("xxe.cdfx", content)})
    assert r.status_code in (201, 422), r.text
    assert "TOP-SECRET" not in r.text
    if r.status_code == 201:
        n = r.json()["version"]["number"]
        assert "TOP-SECRET" not in client.get(f"/api/calibrations/hard/versions/{n}").text
    # and the parser itself, directly
    from calib_store.formats.cdfx import read_cdfx

    try:
        parsed = read_cdfx(content)
    except ValueError:
        return
    assert "TOP-SECRET" not in repr(parsed)
