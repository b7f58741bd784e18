"""The audit log: every change recorded with who, what, when, from where and the content hash; append-only;
hash-chained so that changing, removing or inserting a past entry is detected; CSV export re-checkable with
nothing but hashlib and csv."""

from __future__ import annotations

import csv
import hashlib
import io
import json

import pytest
from sqlalchemy import text
from sqlalchemy.exc import DatabaseError
from sqlmodel import Session

from calib_store import audit
from tests.api.conftest import HILL, app_client, token_for


@pytest.fixture
def logged():
    """An app where an engineer made a calibration and a version, a viewer ran a simulation, and someone
    without rights tried to release."""
    with app_client(max_sim_steps=6000) as c:
        eng = {"Authorization": f"Bearer {token_for(c.app, 'eng', 'engineer')}"}
        view = {"Authorization": f"Bearer {token_for(c.app, 'view', 'viewer')}"}
        assert c.post("/api/calibrations", json={"name": "t1"}, headers=eng).status_code == 201
        v2 = c.post(
            "/api/calibrations/t1/versions",
            headers=eng,
            json={"base_version": 1, "message": "m", "changes": {"SHFT_Up12_kmh": {"description": "x"}}},
        )
        assert v2.status_code == 201
        assert c.post("/api/simulations", json={"scenario": HILL, "noise": False}, headers=view).status_code == 201
        assert c.post("/api/calibrations/t1/versions/2/release", headers=view).status_code == 403
        yield c, v2.json()


def test_changes_are_recorded_with_who_what_where_and_content_hash(logged):
    c, v2 = logged
    entries = c.get("/api/audit", params={"limit": 1000}).json()
    by_action = {}
    for e in entries:
        by_action.setdefault(e["action"], []).append(e)
    cv = by_action["create_version"][0]
    assert (cv["actor"], cv["role"], cv["outcome"], cv["target"]) == (
        "eng",
        "engineer",
        "ok",
        "/api/calibrations/t1/versions",
    )
    assert cv["content_hash"] == v2["content_hash"] and cv["details"]["number"] == 2
    assert cv["client"] == "testclient" and cv["at"].endswith("Z")
    run = by_action["create_simulation"][0]
    assert run["actor"] == "view" and run["details"]["id"] >= 1
    denied = by_action["release_version"][0]
    assert (denied["actor"], denied["outcome"], denied["details"]["status"]) == ("view", "denied", 403)
    # the first start (admin created) is the first entry
    oldest = sorted(entries, key=lambda e: e["id"])[0]
    assert oldest["action"] == "create_user" and oldest["actor"] == "ShiftCal"
    assert [e["id"] for e in entries] == sorted((e["id"] for e in entries), reverse=True)  # newest first
    # a login body's hash (it holds the password) is never recorded
    assert all(e["content_hash"] == "" for e in entries if e["action"] in ("login", "create_token"))


def test_the_chain_checks_and_the_log_is_append_only(logged):
    c, _ = logged
    check = c.get("/api/audit/verify").json()
    assert check["ok"] and check["entries"] >= 5 and check["first_bad_id"] is None
    with Session(c.app.state.engine) as s:
        for sql in ("UPDATE audit_log SET actor = 'someone-else' WHERE id = 2", "DELETE FROM audit_log WHERE id = 2"):
            with pytest.raises(DatabaseError, match="append-only"):
                s.connection().execute(text(sql))
            s.rollback()
    assert c.get("/api/audit/verify").json()["ok"]


def _tamper(engine, sql: str) -> None:
    """Change the log as someone with write access to the database file would: around the triggers."""
    with engine.begin() as conn:
        conn.exec_driver_sql("DROP TRIGGER audit_log_no_update")
        conn.exec_driver_sql("DROP TRIGGER audit_log_no_delete")
        conn.exec_driver_sql(sql)


@pytest.mark.parametrize(
    "sql, reason",
    [
        ("UPDATE audit_log SET actor = 'someone-else' WHERE id = {target}", "changed"),
        ("UPDATE audit_log SET content_hash = '" + "0" * 64 + "' WHERE id = {target}", "changed"),
        ("UPDATE audit_log SET at = '2020-01-01T00:00:00.000000+00:00' WHERE id = {target}", "changed"),
        ("DELETE FROM audit_log WHERE id = {target}", "removed"),
    ],
)
def test_changing_a_past_entry_is_detected(logged, sql, reason):
    c, _ = logged
    entries = sorted(c.get("/api/audit", params={"limit": 1000}).json(), key=lambda e: e["id"])
    target = next(e["id"] for e in entries if e["action"] == "create_version")
    _tamper(c.app.state.engine, sql.format(target=target))
    check = c.get("/api/audit/verify").json()
    assert not check["ok"]
    # the changed entry no longer hashes to its stored hash; a removed one breaks the link of the next
    assert check["first_bad_id"] == (target if reason == "changed" else target + 1)
    assert reason in check["reason"]


def test_rewriting_an_entry_with_its_hash_breaks_the_next_link(logged):
    """Recomputing the changed entry's own hash is not enough: the next entry still names the old one."""
    c, _ = logged
    with Session(c.app.state.engine) as s:
        rows = list(audit.iter_entries(s))
    victim = rows[2]
    fields = {k: getattr(victim, k) for k in audit.FIELDS} | {"actor": "someone-else"}
    forged = audit.entry_hash(victim.prev_hash, fields)
    _tamper(
        c.app.state.engine,
        f"UPDATE audit_log SET actor = 'someone-else', entry_hash = '{forged}' WHERE id = {victim.id}",
    )
    check = c.get("/api/audit/verify").json()
    assert not check["ok"] and check["first_bad_id"] == rows[3].id


def test_csv_export_rechecks_independently(logged):
    c, _ = logged
    r = c.get("/api/audit/export")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert "attachment" in r.headers["content-disposition"]
    rows = list(csv.DictReader(io.StringIO(r.text)))
    assert len(rows) == c.get("/api/audit/verify").json()["entries"]
    prev = "0" * 64
    for row in rows:  # the chain recomputed from the CSV alone, with its documented formula
        canon = json.dumps(
            [
                row[k]
                for k in ("at", "actor", "role", "action", "target", "outcome", "client", "content_hash", "details")
            ],
            ensure_ascii=False,
            separators=(",", ":"),
        )
        assert row["prev_hash"] == prev
        assert hashlib.sha256(f"{prev}\n{canon}".encode()).hexdigest() == row["entry_hash"], row["id"]
        prev = row["entry_hash"]
    assert prev == c.get("/api/audit/verify").json()["head_hash"]


def test_only_releasers_and_admins_read_the_log(logged):
    c, _ = logged
    for role, code in (("viewer", 403), ("engineer", 403), ("releaser", 200)):
        h = {"Authorization": f"Bearer {token_for(c.app, f'r-{role}', role)}"}
        assert c.get("/api/audit", headers=h).status_code == code
        assert c.get("/api/audit/export", headers=h).status_code == code
