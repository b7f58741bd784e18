"""``shiftcal user add|passwd|token|list|set`` on a real database, then the server accepts what it made."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.main import create_app
from backend.settings import Settings

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def db(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'cli.sqlite3'}"
    monkeypatch.setenv("SHIFTCAL_DATABASE_URL", url)
    from backend.settings import get_settings

    get_settings.cache_clear()
    yield url
    get_settings.cache_clear()


def _cli(*args, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "user", *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
        env=None,
    )


def _run(monkeypatch, capsys, *args, stdin: str = "") -> tuple[int, str, str]:
    from backend.cli import main

    monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    code = main(["user", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_user_add_passwd_token_list_set(db, monkeypatch, capsys):
    code, out, _ = _run(
        monkeypatch, capsys, "add", "j.doe", "--role", "engineer", "--password-stdin", stdin="first-password\n"
    )
    assert code == 0 and "created j.doe (engineer)" in out
    code, out, _ = _run(monkeypatch, capsys, "add", "robot", "--role", "viewer")  # not a terminal: generated
    assert code == 0 and "password: " in out
    generated = out.split("password: ")[1].strip()
    code, _, err = _run(monkeypatch, capsys, "add", "j.doe", "--password-stdin", stdin="another-password\n")
    assert code == 2 and "already exists" in err
    code, out, err = _run(monkeypatch, capsys, "token", "j.doe", "--scope", "viewer", "--days", "7", "--label", "CI")
    assert code == 0 and "shown only this once" in err
    token = out.strip()
    code, out, _ = _run(monkeypatch, capsys, "list")
    assert code == 0 and [ln.split()[:2] for ln in out.splitlines()] == [["j.doe", "engineer"], ["robot", "viewer"]]
    code, out, _ = _run(monkeypatch, capsys, "passwd", "j.doe", "--password-stdin", stdin="second-password\n")
    assert code == 0

    app = create_app(Settings(database_url=db, warm_up=False, sweep_workers=0, sim_processes=0))
    with TestClient(app) as c:
        me = c.get("/api/auth/me", headers={"Authorization": f"Bearer {token}"}).json()
        assert (me["name"], me["role"], me["user_role"]) == ("j.doe", "viewer", "engineer")
        b = TestClient(app, base_url="https://testserver")
        assert b.post("/api/auth/login", json={"name": "j.doe", "password": "first-password"}).status_code == 401
        assert b.post("/api/auth/login", json={"name": "j.doe", "password": "second-password"}).status_code == 200
        assert b.post("/api/auth/login", json={"name": "robot", "password": generated}).status_code == 200
        # a viewer-scoped token cannot read the audit log
        assert c.get("/api/audit", headers={"Authorization": f"Bearer {token}"}).status_code == 403

    code, out, _ = _run(monkeypatch, capsys, "set", "robot", "--disable")
    assert code == 0 and "disabled" in out
    with TestClient(app) as c:
        b = TestClient(app, base_url="https://testserver")
        r = b.post("/api/auth/login", json={"name": "robot", "password": generated})
        assert r.status_code == 401 and "disabled" in r.json()["detail"]
        assert (
            _run(monkeypatch, capsys, "add", "boss", "--role", "admin", "--password-stdin", stdin="boss-password\n")[0]
            == 0
        )
        code, out, _ = _run(monkeypatch, capsys, "token", "boss")
        admin_token = out.strip()
        log = c.get("/api/audit", params={"limit": 100}, headers={"Authorization": f"Bearer {admin_token}"}).json()
        cli_entries = [(e["action"], e["target"]) for e in log if e["actor"].startswith("shell:")]
        assert ("create_user", "/api/users/j.doe") in cli_entries and ("update_user", "/api/users/robot") in cli_entries
        assert ("create_token", "/api/users/j.doe") in cli_entries
        assert c.get("/api/audit/verify", headers={"Authorization": f"Bearer {admin_token}"}).json()["ok"]


def test_short_password_and_unknown_user_are_refused(db, monkeypatch, capsys):
    code, _, err = _run(monkeypatch, capsys, "add", "x", "--password-stdin", stdin="short\n")
    assert code == 2 and "at least 8" in err
    code, _, err = _run(monkeypatch, capsys, "token", "nobody")
    assert code == 2 and "not found" in err


def test_console_script_runs(db):
    r = _cli("list")
    assert r.returncode == 0, r.stderr
