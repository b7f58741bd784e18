"""A released version stays exactly as it was released: every state-changing route of the API is tried on it
(as an administrator, the strongest role), and afterwards the version, its dataset, its release stamp and
its exports are byte-for-byte what they were.  The sanctioned deletion (admin with a reason) is tested in
test_auth_roles.py; here it is tried without a reason and by lower roles."""

from __future__ import annotations

import pytest
from sqlalchemy import text
from sqlalchemy.exc import DatabaseError
from sqlmodel import Session

from tests.api.conftest import HILL, app_client, token_for

CAL = "frozen"


def _snapshot(c) -> dict:
    return {
        "info": c.get(f"/api/calibrations/{CAL}/versions/1").json(),
        "versions_1": c.get(f"/api/calibrations/{CAL}/versions", params={"limit": 1}).json(),
        "exports": {
            f: c.get(f"/api/calibrations/{CAL}/versions/1/export", params={"format": f}).content
            for f in ("dcm", "cdfx", "json", "csv", "h")
        },
    }


def _write_requests(c, dump: bytes) -> dict[str, list[dict]]:
    """For every state-changing operation: requests aimed at the released version (or its calibration)."""
    base = f"/api/calibrations/{CAL}"
    up = c.get(f"{base}/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]["values"]
    return {
        "create_calibration": [
            {"url": "/api/calibrations", "json": {"name": CAL, "from_calibration": "paper-default"}}
        ],
        "create_version": [
            {
                "url": f"{base}/versions",
                "json": {
                    "base_version": 1,
                    "message": "edit on the released base",
                    "changes": {"SHFT_Up12_kmh": {"values": [v + 1 for v in up]}},
                },
            },
            {"url": f"{base}/versions", "json": {"base_version": 1, "changes": {"SHFT_Up12_kmh": None}}},
        ],
        "change_parameter_definition": [
            {
                "method": "PUT",
                "url": f"{base}/parameters/SHFT_Up12_kmh/definition",
                "json": {"base_version": 1, "message": "widen the limit", "max": 500.0},
            }
        ],
        "import_calibration": [
            {"url": f"{base}/import", "files": {"file": ("again.json", dump)}, "data": {"base_version": "1"}}
        ],
        "preview_import": [
            {"url": f"{base}/import/preview", "files": {"file": ("again.json", dump)}, "data": {"base_version": "1"}}
        ],
        "release_version": [{"url": f"{base}/versions/1/release"}],
        "delete_calibration": [
            {"method": "DELETE", "url": base},
            {"method": "DELETE", "url": base, "params": {"reason": "x"}, "role": "releaser"},
        ],
        "create_simulation": [
            {"url": "/api/simulations", "json": {"scenario": HILL, "calibration": CAL, "version": 1, "noise": False}}
        ],
        "create_sweep": [
            {
                "url": "/api/sweeps",
                "json": {
                    "scenario": HILL,
                    "calibration": CAL,
                    "version": 1,
                    "masses_kg": [14400],
                    "peak_grades_deg": [4],
                    "strategies": ["baseline"],
                },
            }
        ],
        "login": [{"url": "/api/auth/login", "json": {"name": "admin", "password": "not-the-password"}}],
        "logout": [{"url": "/api/auth/logout"}],
        "create_token": [{"url": "/api/auth/tokens", "json": {"label": "t"}}],
        "revoke_token": [{"method": "DELETE", "url": "/api/auth/tokens/999999"}],
        "create_user": [{"url": "/api/users", "json": {"name": "newbie", "role": "viewer"}}],
        "update_user": [{"method": "PATCH", "url": "/api/users/newbie", "json": {"role": "engineer"}}],
    }


def test_released_version_unchanged_after_every_write_route():
    with app_client(sweep_workers=0, max_sim_steps=6000) as c:
        tokens = {r: token_for(c.app, f"u-{r}", r) for r in ("viewer", "engineer", "releaser", "admin")}
        c.headers["Authorization"] = f"Bearer {tokens['admin']}"
        assert c.post("/api/calibrations", json={"name": CAL}).status_code == 201
        assert c.post(f"/api/calibrations/{CAL}/versions/1/release").status_code == 200
        before = _snapshot(c)
        assert before["info"]["released"] and before["info"]["released_by"] == "u-admin"
        dump = before["exports"]["json"]

        ops = {
            op["operationId"]: method.upper()
            for item in c.app.openapi()["paths"].values()
            for method, op in item.items()
            if method in ("post", "put", "patch", "delete")
        }
        plan = _write_requests(c, dump)
        assert set(plan) == set(ops), f"write routes without a request in this test: {sorted(set(ops) - set(plan))}"
        answers = {}
        for op, requests in plan.items():
            for req in requests:
                req = dict(req)
                role = req.pop("role", "admin")
                method = req.pop("method", ops[op])
                r = c.request(method, headers={"Authorization": f"Bearer {tokens[role]}"}, **req)
                answers.setdefault(op, []).append(r.status_code)
                assert r.status_code < 500, (op, r.text)
        # the writes that could have touched it were refused or made new versions
        assert answers["create_calibration"] == [409]
        assert answers["create_version"] == [201, 409]  # v2 made from v1; the second is now stale
        assert answers["change_parameter_definition"] == [409]  # stale: v2 is the head now
        assert answers["import_calibration"] == [409]
        assert answers["release_version"] == [200]  # idempotent: the first release stands
        assert answers["delete_calibration"] == [422, 403]

        after = _snapshot(c)
        assert after["info"] == before["info"]
        assert after["exports"] == before["exports"]
        assert after["versions_1"] == before["versions_1"]
        assert c.get(f"/api/calibrations/{CAL}").json()["reference_version"] == 1


def test_the_database_refuses_to_change_a_released_version():
    with app_client() as c:
        assert c.post("/api/calibrations", json={"name": CAL}).status_code == 201
        assert c.post(f"/api/calibrations/{CAL}/versions/1/release").status_code == 200
        with Session(c.app.state.engine) as s:
            for sql in (
                "UPDATE calib_version SET author = 'x'",
                "UPDATE calib_version SET released_by = 'x'",
                "DELETE FROM calib_version",
                "UPDATE calib_version_data SET data = x'00'",
                "DELETE FROM calib_version_data",
            ):
                with pytest.raises(DatabaseError):
                    s.connection().execute(text(sql))
                s.rollback()
        v = c.get(f"/api/calibrations/{CAL}/versions/1").json()
        assert v["released_by"] == "ann" and v["author"] == "ann"
