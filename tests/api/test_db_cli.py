"""``shiftcal db upgrade|current``: a database of the release before Alembic upgraded from the shell, on SQLite
and PostgreSQL; the database named by ``--database-url`` or by ``SHIFTCAL_DATABASE_URL``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy import text

from backend.cli import main
from calib_store.db import VERSION_TABLE, head_revision, make_engine
from tests.db_backends import BACKENDS, pg_test_url, worker_id
from tests.schema_snapshot import load_legacy

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(params=BACKENDS)
def legacy_url(request, tmp_path):
    """A database of the release before Alembic (the frozen fixture), on this test's backend."""
    url = f"sqlite:///{tmp_path / 'old.sqlite3'}" if request.param == "sqlite" else pg_test_url(worker_id(request))
    load_legacy(url)
    return url


def _db(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["db", *args])
    got = capsys.readouterr()
    return code, got.out, got.err


def test_db_current_and_upgrade_on_a_database_of_the_release_before_alembic(legacy_url, capsys):
    url = ["--database-url", legacy_url]
    code, out, _ = _db(capsys, "current", *url)
    assert code == 0 and out.startswith("0003 (schema 3 of the releases before Alembic"), out
    assert _db(capsys, "current", "--check", *url)[0] == 1  # not at the head

    code, out, _ = _db(capsys, "upgrade", "--to", "0004", *url)
    assert code == 0, out
    assert "schema 3 of the releases before Alembic stamped 0003" in out
    assert "applied 0004 run_tables" in out and "at 0004;" in out and "1 revision applied" in out
    code, out, _ = _db(capsys, "current", *url)
    assert out.strip() == f"0004 run_tables (behind the head {head_revision()}: run 'shiftcal db upgrade')"

    code, out, _ = _db(capsys, "upgrade", *url)
    assert code == 0 and "applied 0005 audit_log_filters" in out and f"at {head_revision()} (head)" in out, out
    assert "***" in out or legacy_url.startswith("sqlite")  # a password is not printed
    code, out, _ = _db(capsys, "current", "--check", *url)
    assert code == 0 and out.strip() == f"{head_revision()} audit_log_filters (head)"
    code, out, _ = _db(capsys, "upgrade", *url)
    assert code == 0 and "0 revisions applied" in out


def test_db_refuses_an_unknown_revision_and_a_newer_database(tmp_path, capsys):
    url = ["--database-url", f"sqlite:///{tmp_path / 'db.sqlite3'}"]
    code, _, err = _db(capsys, "upgrade", "--to", "0099", *url)
    assert code == 2 and "unknown schema revision '0099'" in err
    assert _db(capsys, "upgrade", *url)[0] == 0
    engine = make_engine(url[1])
    with engine.begin() as conn:
        conn.execute(text(f"UPDATE {VERSION_TABLE} SET version_num = '0099'"))
    engine.dispose()
    for cmd in ("current", "upgrade"):
        code, _, err = _db(capsys, cmd, *url)
        assert code == 1 and "0099" in err and "newer release" in err, err


def test_db_upgrade_reads_shiftcal_database_url(tmp_path):
    """As a console script would run it: a subprocess, the database from the environment only."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SHIFTCAL_")}
    env["SHIFTCAL_DATABASE_URL"] = f"sqlite:///{tmp_path / 'env.sqlite3'}"

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "backend.cli", "db", *args],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=REPO,
            env=env,
        )

    done = cli("current")
    assert done.returncode == 0 and "no schema (an empty database)" in done.stdout, done.stdout + done.stderr
    done = cli("upgrade")
    assert done.returncode == 0 and "5 revisions applied" in done.stdout, done.stdout + done.stderr
    assert (tmp_path / "env.sqlite3").is_file()
    done = cli("current", "--check")
    assert done.returncode == 0 and done.stdout.strip().endswith("(head)"), done.stdout + done.stderr
