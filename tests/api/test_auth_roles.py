"""Who may do what, over HTTP: every route of the OpenAPI schema has a role, and every role is tried on every
route (allowed, or 401 for nobody / 403 for too low a role); tokens expire and are revoked; the read-only,
four-eyes and deletion policies; the signed-in user is recorded, never a typed name."""

from __future__ import annotations

import time
from datetime import timedelta

import pytest
from sqlmodel import Session

from backend.services.auth import PUBLIC, ROUTE_ROLES
from calib_store import accounts
from tests.api.conftest import HILL, app_client, detail_message, token_for

ROLES = ["viewer", "engineer", "releaser", "admin"]
CAL = "work"  # a copy of paper-default (paper-default itself is read-only)


def _operations(client) -> dict[str, tuple[str, str]]:
    """operationId → (method, path) of every operation in the app's OpenAPI schema."""
    ops = {}
    for path, item in client.app.openapi()["paths"].items():
        for method, op in item.items():
            if method in {"get", "post", "put", "patch", "delete"}:
                ops[op["operationId"]] = (method.upper(), path)
    return ops


@pytest.fixture(scope="module")
def world():
    """An app with one account per role, a calibration copy, a run and a sweep."""
    with app_client(sweep_workers=0, max_sim_steps=6000) as c:
        tokens = {role: token_for(c.app, f"u-{role}", role) for role in ROLES}
        c.headers["Authorization"] = f"Bearer {tokens['admin']}"
        assert c.post("/api/calibrations", json={"name": CAL}).status_code == 201
        run = c.post("/api/simulations", json={"scenario": HILL, "noise": False})
        assert run.status_code == 201, run.text
        sweep = c.post(
            "/api/sweeps",
            json={
                "scenario": HILL,
                "calibration": CAL,
                "masses_kg": [14400],
                "peak_grades_deg": [4],
                "strategies": ["baseline"],
            },
        )
        assert sweep.status_code == 202, sweep.text
        sid = sweep.json()["id"]
        for _ in range(600):
            if c.get(f"/api/sweeps/{sid}").json()["status"] in ("done", "failed"):
                break
            time.sleep(0.1)
        del c.headers["Authorization"]
        yield {"client": c, "tokens": tokens, "run": run.json()["id"], "sweep": sid}


def test_every_openapi_route_declares_a_role(world):
    """One table names the role of every operation; none is missing, none is stale."""
    ops = _operations(world["client"])
    missing = sorted(set(ops) - set(ROUTE_ROLES))
    assert not missing, f"operations without a role in backend.services.auth.ROUTE_ROLES: {missing}"
    stale = sorted(set(ROUTE_ROLES) - set(ops))
    assert not stale, f"ROUTE_ROLES names operations the API does not have: {stale}"
    assert set(ROUTE_ROLES.values()) <= set(ROLES) | {PUBLIC}


def _request(world, op: str, method: str, path: str) -> dict:
    """Arguments of a request to ``op`` that an authorised caller may make without harm (unknown ids where
    the operation would delete or revoke something real)."""
    params = {
        "name": CAL,
        "n": "1",
        "param": "SHFT_Up12_kmh",
        "run_id": str(world["run"]),
        "sweep_id": str(world["sweep"]),
        "token_id": "999999",
        "scenario_id": HILL,
    }
    if op in ("delete_calibration",):
        params["name"] = "no-such-calibration"
    if op == "update_user":
        params["name"] = "no-such-user"
    url = path.format(**params)
    kw: dict = {}
    if op == "diff_versions":
        kw["params"] = {"from": 1, "to": 1}
    elif op == "compare_runs":
        kw["params"] = {"runs": str(world["run"])}
    elif op == "import_calibration":
        kw["files"] = {"file": ("x.json", b"{}")}
    elif method in ("POST", "PATCH"):
        kw["json"] = {}
    return {"method": method, "url": url, **kw}


@pytest.mark.parametrize("role", [None, *ROLES])
def test_every_role_against_every_route(world, role):
    """Each role gets through to every route its rank allows (any status but 401/403) and is refused the
    others: 401 without credentials, 403 with too low a role."""
    c = world["client"]
    headers = {"Authorization": f"Bearer {world['tokens'][role]}"} if role else {}
    rank = ROLES.index(role) if role else -1
    wrong = []
    for op, (method, path) in sorted(_operations(c).items()):
        need = ROUTE_ROLES[op]
        allowed = need == PUBLIC or (role is not None and rank >= ROLES.index(need))
        r = c.request(headers=headers, **_request(world, op, method, path))
        if allowed and r.status_code in (401, 403):
            wrong.append(f"{op} ({need}) refused {role}: {r.status_code} {r.text[:120]}")
        if not allowed:
            expected = 401 if role is None else 403
            if r.status_code != expected:
                wrong.append(f"{op} ({need}) gave {role} {r.status_code}, expected {expected}: {r.text[:120]}")
            elif role is None:
                assert r.headers.get("www-authenticate", "").startswith("Bearer")
    assert not wrong, "\n".join(wrong)


def test_expired_revoked_and_disabled_credentials_are_refused(world):
    c = world["client"]
    app = c.app
    with Session(app.state.engine) as s:
        user = accounts.create_user(s, "short-lived", "engineer")
        secret, _ = accounts.issue_token(s, user, lifetime=timedelta(milliseconds=300))
    h = {"Authorization": f"Bearer {secret}"}
    assert c.get("/api/calibrations", headers=h).status_code == 200
    time.sleep(0.4)
    r = c.get("/api/calibrations", headers=h)
    assert r.status_code == 401 and "expired" in detail_message(r)

    secret = token_for(app, "revoker", "engineer")
    h = {"Authorization": f"Bearer {secret}"}
    tokens = c.get("/api/auth/tokens", headers=h).json()
    assert [t["active"] for t in tokens] == [True] and secret.startswith(tokens[0]["prefix"])
    r = c.delete(f"/api/auth/tokens/{tokens[0]['id']}", headers=h)
    assert r.status_code == 200 and r.json()["revoked_at"]
    r = c.get("/api/calibrations", headers=h)
    assert r.status_code == 401 and "revoked" in detail_message(r)

    secret = token_for(app, "leaver", "engineer")
    admin = {"Authorization": f"Bearer {world['tokens']['admin']}"}
    assert c.patch("/api/users/leaver", json={"disabled": True}, headers=admin).status_code == 200
    r = c.get("/api/calibrations", headers={"Authorization": f"Bearer {secret}"})
    assert r.status_code == 401 and "disabled" in detail_message(r)

    r = c.get("/api/calibrations", headers={"Authorization": "Bearer sc_not-a-token"})
    assert r.status_code == 401 and "unknown" in detail_message(r)
    r = c.get("/api/calibrations", headers={"Authorization": "Basic YWRtaW46eA=="})
    assert r.status_code == 401


def test_token_scope_caps_the_role(world):
    """An admin's token with scope viewer may read and simulate, not write; a scope above the role is refused."""
    c = world["client"]
    h = {"Authorization": f"Bearer {token_for(c.app, 'u-admin', scope='viewer')}"}
    assert c.get("/api/calibrations", headers=h).status_code == 200
    r = c.post("/api/calibrations", json={"name": "nope"}, headers=h)
    assert r.status_code == 403 and "viewer" in detail_message(r)
    eng = {"Authorization": f"Bearer {world['tokens']['engineer']}"}
    r = c.post("/api/auth/tokens", json={"scope": "admin"}, headers=eng)
    assert r.status_code == 422 and "exceeds" in detail_message(r)
    r = c.post("/api/auth/tokens", json={"scope": "viewer", "label": "ci", "expires_days": 7}, headers=eng)
    assert r.status_code == 201
    new = r.json()
    assert new["token"].startswith("sc_") and new["scope"] == "viewer"
    listed = c.get("/api/auth/tokens", headers=eng).json()
    assert all("token" not in t for t in listed) and new["id"] in [t["id"] for t in listed]
    me = c.get("/api/auth/me", headers={"Authorization": f"Bearer {new['token']}"}).json()
    assert (me["name"], me["role"], me["user_role"], me["via"]) == ("u-engineer", "viewer", "engineer", "token")


def test_identity_is_the_signed_in_user_never_a_typed_name(world):
    c = world["client"]
    eng = {"Authorization": f"Bearer {world['tokens']['engineer']}"}
    rel = {"Authorization": f"Bearer {world['tokens']['releaser']}"}
    r = c.post("/api/calibrations", json={"name": "who", "author": "mallory"}, headers=eng)
    assert r.status_code == 201 and r.json()["last_author"] == "u-engineer"
    up = c.get("/api/calibrations/who/versions/1", headers=eng).json()["dataset"]["parameters"]["SHFT_Up12_kmh"]
    r = c.post(
        "/api/calibrations/who/versions",
        headers=eng,
        json={  # an edit that changes nothing is a 422
            "base_version": 1,
            "author": "mallory",
            "message": "m",
            "changes": {"SHFT_Up12_kmh": {"values": [v + 1 for v in up["values"]]}},
        },
    )
    assert r.status_code == 201 and r.json()["author"] == "u-engineer"
    dump = c.get("/api/calibrations/who/versions/1/export", params={"format": "json"}, headers=eng).content
    r = c.post(
        "/api/calibrations/who/import",
        files={"file": ("who.json", dump)},
        data={"author": "mallory", "base_version": "2"},
        headers=eng,
    )
    assert r.status_code == 201, r.text
    assert r.json()["version"]["author"] == "u-engineer"
    r = c.post("/api/calibrations/who/versions/1/release", params={"author": "mallory"}, headers=rel)
    assert r.status_code == 200 and r.json()["released_by"] == "u-releaser"
    versions = c.get("/api/calibrations/who/versions", headers=rel).json()
    assert versions[0]["released_by"] == "u-releaser"
    assert {v["author"] for v in versions} == {"u-engineer"}
    viewer = {"Authorization": f"Bearer {world['tokens']['viewer']}"}
    run = c.post("/api/simulations", json={"scenario": HILL, "noise": False}, headers=viewer)
    assert run.status_code == 201 and run.json()["created_by"] == "u-viewer"
    assert c.get(f"/api/simulations/{run.json()['id']}", headers=viewer).json()["created_by"] == "u-viewer"
    admin = {"Authorization": f"Bearer {world['tokens']['admin']}"}
    assert c.get(f"/api/sweeps/{world['sweep']}", headers=admin).json()["created_by"] == "u-admin"


def test_paper_default_is_read_only(world):
    c = world["client"]
    admin = {"Authorization": f"Bearer {world['tokens']['admin']}"}
    for method, url, kw in [
        ("POST", "/api/calibrations/paper-default/versions", {"json": {"base_version": 1, "changes": {}}}),
        ("POST", "/api/calibrations/paper-default/import", {"files": {"file": ("x.json", b"{}")}}),
        ("POST", "/api/calibrations/paper-default/versions/1/release", {}),
        ("DELETE", "/api/calibrations/paper-default", {"params": {"reason": "x"}}),
    ]:
        r = c.request(method, url, headers=admin, **kw)
        assert r.status_code == 403 and "read-only" in detail_message(r), (url, r.text)
    assert c.get("/api/calibrations/paper-default", headers=admin).json()["head_version"] == 1
    r = c.post("/api/calibrations", json={"name": "my-copy", "from_calibration": "paper-default"}, headers=admin)
    assert r.status_code == 201


def test_four_eyes_release_needs_a_second_person():
    with app_client(four_eyes_release=True) as c:
        a = {"Authorization": f"Bearer {token_for(c.app, 'alice', 'releaser')}"}
        b = {"Authorization": f"Bearer {token_for(c.app, 'bob', 'releaser')}"}
        assert c.post("/api/calibrations", json={"name": "fe"}, headers=a).status_code == 201
        r = c.post("/api/calibrations/fe/versions/1/release", headers=a)
        assert r.status_code == 403 and "four-eyes" in detail_message(r)
        assert c.get("/api/calibrations/fe", headers=a).json()["reference_version"] is None
        r = c.post("/api/calibrations/fe/versions/1/release", headers=b)
        assert r.status_code == 200 and r.json()["released_by"] == "bob"


# every spelling of "version 1" a lax parser could take for 1: none may reach the release as another number
NON_CANONICAL_ONE = ["1.0", "1.00", "01", "+1", "1e0", "%201", "1%20", "0x1", "1_0"]


def test_four_eyes_release_holds_for_every_spelling_of_the_number_and_every_credential():
    """The check is made on the number the route parsed, under the release's lock: "1.0" (which pydantic's
    lax mode once took for 1 while the policy's int() did not) is refused as a path of no version, and the
    author cannot release v1 with a token or with a browser session."""
    from argon2 import PasswordHasher
    from fastapi.testclient import TestClient

    with app_client(four_eyes_release=True) as c:
        with Session(c.app.state.engine) as s:
            accounts.create_user(s, "alice", "releaser", password_hash=PasswordHasher().hash("correct horse battery"))
        a = {"Authorization": f"Bearer {token_for(c.app, 'alice', 'releaser')}"}
        assert c.post("/api/calibrations", json={"name": "fe"}, headers=a).status_code == 201
        for spelt in NON_CANONICAL_ONE:
            r = c.post(f"/api/calibrations/fe/versions/{spelt}/release", headers=a)
            assert r.status_code == 422, (spelt, r.status_code, r.text)
            assert "decimal digits" in r.text and "n" in [
                p["field"].split(".")[-1] for p in r.json()["detail"]["problems"]
            ]
        r = c.post("/api/calibrations/fe/versions/1/release", headers=a)
        assert r.status_code == 403 and "four-eyes" in detail_message(r) and "'alice'" in detail_message(r)
        # a browser session of the same account: the same refusal (the check does not depend on the credential)
        b = TestClient(c.app, base_url="https://testserver")
        login = b.post("/api/auth/login", json={"name": "alice", "password": "correct horse battery"})
        assert login.status_code == 200, login.text
        csrf = {"X-CSRF-Token": login.json()["csrf_token"]}
        for spelt in ["1", *NON_CANONICAL_ONE]:
            r = b.post(f"/api/calibrations/fe/versions/{spelt}/release", headers=csrf)
            assert r.status_code in (403, 422), (spelt, r.status_code, r.text)
        info = c.get("/api/calibrations/fe", headers=a).json()
        assert info["reference_version"] is None
        assert c.get("/api/calibrations/fe/versions/1/release", headers=a).json()["released"] is False
        # the same numbers elsewhere: one spelling per resource
        for path in ("/api/calibrations/fe/versions/1.0", "/api/simulations/1.0", "/api/sweeps/01"):
            assert c.get(path, headers=a).status_code == 422, path
        # a second releaser may; the author may release what another wrote
        bob = {"Authorization": f"Bearer {token_for(c.app, 'bob', 'releaser')}"}
        r = c.post("/api/calibrations/fe/versions/1/release", headers=bob)
        assert r.status_code == 200 and r.json()["released_by"] == "bob"


def test_deleting_a_released_calibration_needs_admin_and_a_reason(world):
    c = world["client"]
    admin = {"Authorization": f"Bearer {world['tokens']['admin']}"}
    eng = {"Authorization": f"Bearer {world['tokens']['engineer']}"}
    assert c.post("/api/calibrations", json={"name": "gone"}, headers=admin).status_code == 201
    assert c.post("/api/calibrations/gone/versions/1/release", headers=admin).status_code == 200
    r = c.delete("/api/calibrations/gone", params={"reason": "wrong truck"}, headers=eng)
    assert r.status_code == 403
    r = c.delete("/api/calibrations/gone", headers=admin)
    assert r.status_code == 422 and "reason" in detail_message(r)
    assert c.get("/api/calibrations/gone", headers=admin).status_code == 200
    r = c.delete("/api/calibrations/gone", params={"reason": "wrong truck"}, headers=admin)
    assert r.status_code == 200 and r.json() == {"name": "gone", "versions_deleted": 1, "released": True}
    assert c.get("/api/calibrations/gone", headers=admin).status_code == 404
    entry = c.get("/api/audit", params={"action": "delete_calibration"}, headers=admin).json()[0]
    assert entry["actor"] == "u-admin" and entry["outcome"] == "ok" and "wrong+truck" in entry["details"]["query"]
    # an unreleased calibration needs no reason
    assert c.post("/api/calibrations", json={"name": "draft"}, headers=admin).status_code == 201
    assert c.delete("/api/calibrations/draft", headers=admin).status_code == 200


def test_a_boolean_is_not_a_number_in_a_request_body(world):
    """JSON true/false where a number is asked (a token's lifetime, a calibration version, a seed) is a
    422 naming the field; pydantic's lax mode had taken ``expires_days: true`` for a token of one day
    (found by the schema-driven checks) and nothing was refused."""
    c = world["client"]
    eng = {"Authorization": f"Bearer {world['tokens']['engineer']}"}
    before = len(c.get("/api/auth/tokens", headers=eng).json())
    r = c.post("/api/auth/tokens", json={"scope": "viewer", "expires_days": True}, headers=eng)
    assert r.status_code == 422 and "expires_days" in r.text
    assert len(c.get("/api/auth/tokens", headers=eng).json()) == before
    for body in ({"scenario": "hill-10deg", "seed": True}, {"scenario": "hill-10deg", "version": True}):
        r = c.post("/api/simulations", json=body, headers=eng)
        assert r.status_code == 422 and next(iter(body.keys() - {"scenario"})) in r.text, r.text
    r = c.post("/api/simulations", json={"scenario": "hill-10deg", "seed": 1}, headers=eng)
    assert r.status_code in (200, 201, 202), r.text
