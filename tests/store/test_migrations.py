"""Schema revisions (calib_store/migrations): the models and the revisions cannot drift, databases of the release
before Alembic upgrade in place, a revision adding a column reaches new and old databases alike, and the
revisions run once, in order, each in its own transaction, serialised across processes.

Every test runs on SQLite and on PostgreSQL (skipped, saying why, when no server answers:
``SHIFTCAL_TEST_PG_URL``), except the SQLite-only table rebuild.
"""

from __future__ import annotations

import ast
import shutil
import threading
import time
from pathlib import Path

import pytest
import sqlalchemy as sa
from sqlalchemy import Column, String, text
from sqlalchemy.exc import DBAPIError
from sqlmodel import Session

from calib_store import accounts, audit, runs
from calib_store import db as store_db
from calib_store.db import (
    LEGACY_TABLE,
    MIGRATIONS_DIR,
    VERSION_TABLE,
    SchemaError,
    current_revision,
    head_revision,
    make_engine,
    revisions,
    schema_state,
    upgrade,
)
from calib_store.repository import create_version, get_version, list_calibrations, list_versions
from tests.db_backends import BACKENDS, pg_test_url, worker_id
from tests.schema_snapshot import build_from_models, describe, differences, load_legacy, model_metadata

HEAD = head_revision()


@pytest.fixture(params=BACKENDS)
def new_url(request, tmp_path):
    """``new_url(name)``: the URL of an empty database of this test's backend, one per name."""

    def make(name: str) -> str:
        if request.param == "sqlite":
            return f"sqlite:///{tmp_path / (name + '.sqlite3')}"
        return pg_test_url(f"{worker_id(request)}_{name}")

    make.backend = request.param  # type: ignore[attr-defined]
    return make


def _engine(url: str):
    return make_engine(url)


def _legacy_engine(url: str):
    load_legacy(url)
    return _engine(url)


def _assert_same(a, b, names):
    diffs = differences(a, b, names)
    assert not diffs, "\n".join(diffs)


# ------------------------------------------------------------------------------------ models vs revisions


def test_a_new_database_upgraded_to_head_has_exactly_the_models_schema(new_url):
    """tables.py + runs.py (create_all) + schema.py's triggers == the revisions applied to an empty database."""
    fresh, models = _engine(new_url("fresh")), _engine(new_url("models"))
    assert upgrade(fresh) == [s.revision for s in revisions()]
    build_from_models(models)
    got, want = describe(fresh), describe(models)
    assert len(got["tables"]) == 14 and len(got["triggers"]) == 10  # what is compared is not empty
    _assert_same(got, want, ("revisions", "models"))
    with fresh.connect() as conn:
        assert conn.execute(text(f"SELECT version_num FROM {VERSION_TABLE}")).scalars().all() == [HEAD]
    fresh.dispose()
    models.dispose()


def test_every_revision_is_frozen_its_imports_are_alembic_and_sqlalchemy_only():
    """A revision that imported the models (calib_store.tables, runs, schema) would change with them."""
    files = sorted((MIGRATIONS_DIR / "versions").glob("[0-9][0-9][0-9][0-9]_*.py"))
    assert [f.name[:4] for f in files] == [s.revision for s in revisions()]
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            assert all(n.split(".")[0] in ("__future__", "alembic", "sqlalchemy") for n in names), (f.name, names)


def test_the_revisions_must_be_one_numbered_line(tmp_path):
    loc = _copy_scripts(tmp_path)
    (loc / "versions" / "0007_gap.py").write_text(
        'revision = "0007"\ndown_revision = "0005"\n\n\ndef upgrade():\n    pass\n'
    )
    with pytest.raises(SchemaError, match="numbered 0001, 0002"):
        revisions(loc)


# ------------------------------------------------------------------------- the release before Alembic


def _check_legacy_data(engine) -> None:
    """Everything the fixture's release wrote is there, readable, and still guarded by its triggers."""
    with Session(engine) as s:
        assert [c.name for c in list_calibrations(s)] == ["truck-a"]
        vs = list_versions(s, "truck-a")
        assert [(v.number, v.parent, v.author, v.released) for v in vs] == [
            (1, None, "alice", True),
            (2, 1, "alice", False),
        ]
        info1, ds1 = get_version(s, "truck-a", 1)
        _, ds2 = get_version(s, "truck-a", 2)
        assert info1.released_by == "bob"
        big = ds1.parameters["TEST_BigMap"].values  # stored as a shared blob by the old release
        assert big == [[round(1.5 + 0.0137 * i * j, 4) for j in range(32)] for i in range(32)]
        assert ds2.parameters["TEST_BigMap"].values == big
        assert ds2.parameters["SHFT_Up12_kmh"].values == [11.0, 14.0, 18.0, 23.0, 27.0, 30.0]
        conn = s.connection()
        assert conn.execute(text("SELECT COUNT(*) FROM calib_blob")).scalar() == 1
        assert conn.execute(text("SELECT COUNT(*) FROM calib_blob_ref")).scalar() == 2
        assert [(u.name, u.role) for u in accounts.list_users(s)] == [("ann", "engineer")]
        tokens = conn.execute(text("SELECT kind, label, csrf_token IS NOT NULL FROM auth_token ORDER BY id")).all()
        assert [tuple(t) for t in tokens] == [("api", "CI", False), ("session", "", True)]
        assert conn.execute(text("SELECT nonce FROM auth_oidc_state WHERE state = 'st-1'")).scalar() == "n-1"
        chain = audit.verify_chain(s)
        assert chain.ok and chain.entries == 3, chain
        assert [e.action for e in audit.list_entries(s, actor="admin")] == ["release", "create_token", "create_user"]
        (run,) = runs.list_runs(s)
        assert (run.calibration, run.version, run.created_by, run.noise) == ("truck-a", 2, "ann", True)
        trace = runs.decode_trace(runs.get_trace_blob(s, run.id or 0))
        assert len(trace["t_s"]) == 100 and trace["gear"].max() == 1
    (job,) = runs.list_sweep_jobs(engine)
    assert (job.status, job.done, job.total) == ("done", 4, 4)
    # the triggers the old release made still hold
    for stmt in (
        "UPDATE calib_version_data SET data = data WHERE number = 2",
        "DELETE FROM calib_version WHERE number = 1",
        "DELETE FROM audit_log",
    ):
        with engine.connect() as conn, pytest.raises(DBAPIError), conn.begin():
            conn.execute(text(stmt))
    # and new rows go on from the old ones (PostgreSQL: the sequences were carried over)
    with Session(engine) as s:
        v3 = create_version(s, "truck-a", base_version=2, author="ann", changes={"VEH_Mass0_kg": {"values": 7e3}})
        assert v3.number == 3
        accounts.create_user(s, "carl", "viewer")
        audit.append(s, actor="ann", action="create_version", target="truck-a/3")
        assert audit.verify_chain(s).entries == 4 and audit.verify_chain(s).ok


def test_the_previous_release_database_upgrades_in_place_to_the_same_schema(new_url):
    old = _legacy_engine(new_url("old"))
    before = schema_state(old)
    assert (before.revision, before.legacy, before.at_head) == ("0003", 3, False)
    t0 = time.perf_counter()
    assert upgrade(old) == [s.revision for s in revisions()][3:]  # 0001..0003 stamped, the rest applied
    print(f"upgrade of the {new_url.backend} fixture database: {1000 * (time.perf_counter() - t0):.0f} ms")
    assert current_revision(old) == HEAD and schema_state(old).at_head
    with old.connect() as conn:
        assert not sa.inspect(conn).has_table(LEGACY_TABLE)
    fresh = _engine(new_url("fresh"))
    upgrade(fresh)
    _assert_same(describe(old), describe(fresh), ("upgraded old", "new"))
    _check_legacy_data(old)
    assert upgrade(old) == []  # a second start has nothing to do
    old.dispose()
    fresh.dispose()


def test_a_database_at_an_earlier_legacy_number_takes_the_revisions_after_it(new_url):
    """Schema 1 of the releases before Alembic (calib_schema_migrations holding only 1) is stamped 0001."""
    url = new_url("old1")
    eng = _engine(url)
    upgrade(eng, "0001")
    with eng.begin() as conn:  # what those releases recorded instead of Alembic's table
        conn.execute(text(f"DROP TABLE {VERSION_TABLE}"))
        conn.execute(
            text(f"CREATE TABLE {LEGACY_TABLE} (version INTEGER PRIMARY KEY, name VARCHAR, applied_at VARCHAR)")
        )
        conn.execute(text(f"INSERT INTO {LEGACY_TABLE} VALUES (1, 'initial', '2026-01-01')"))
    assert schema_state(eng).legacy == 1
    assert upgrade(eng) == ["0002", "0003", "0004", "0005"]
    fresh = _engine(new_url("fresh"))
    upgrade(fresh)
    _assert_same(describe(eng), describe(fresh), ("upgraded schema 1", "new"))
    eng.dispose()
    fresh.dispose()


# ---------------------------------------------------------------------- a new revision: column + ALTER


def _copy_scripts(tmp_path: Path) -> Path:
    loc = tmp_path / "migrations"
    (loc / "versions").mkdir(parents=True)
    for f in (MIGRATIONS_DIR / "versions").glob("*.py"):
        shutil.copy2(f, loc / "versions" / f.name)
    return loc


ADD_TAGS = '''"""0006 calibration_tags: a throw-away revision of the tests."""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"


def upgrade():
    op.add_column("calib_calibration", sa.Column("tags", sa.String(), server_default="", nullable=False))
    op.execute("UPDATE calib_calibration SET tags = 'upgraded'")
'''


def test_a_revision_adding_a_column_brings_new_and_old_databases_to_the_same_schema(new_url, tmp_path):
    """The collision of the old scheme: a column added to a model, and a migration that adds it with ALTER.  A
    revision never reads the models, so a new database does not have the column before 0006 adds it."""
    loc = _copy_scripts(tmp_path)
    (loc / "versions" / "0006_calibration_tags.py").write_text(ADD_TAGS)
    md = model_metadata()  # the models with the new column
    md.tables["calib_calibration"].append_column(Column("tags", String, nullable=False, server_default=""))
    models = _engine(new_url("models"))
    build_from_models(models, md)
    fresh = _engine(new_url("fresh"))
    assert upgrade(fresh, location=loc)[-1] == "0006"
    old = _legacy_engine(new_url("old"))
    assert upgrade(old, location=loc) == ["0004", "0005", "0006"]
    _assert_same(describe(fresh), describe(models), ("new + 0006", "models + tags"))
    _assert_same(describe(old), describe(models), ("old + 0006", "models + tags"))
    with old.connect() as conn:
        assert conn.execute(text("SELECT name, tags FROM calib_calibration")).all() == [("truck-a", "upgraded")]
    # without 0006 the comparison sees the missing column: what the drift test above would report
    plain = _engine(new_url("plain"))
    upgrade(plain)
    assert differences(describe(plain), describe(models)) == [
        "/tables/calib_calibration/columns/tags: only in b: "
        + repr(describe(models)["tables"]["calib_calibration"]["columns"]["tags"])
    ]
    for e in (models, fresh, old, plain):
        e.dispose()


FAILING = '''"""0006 broken: adds a column, then fails."""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"


def upgrade():
    op.add_column("calib_calibration", sa.Column("z", sa.String(), nullable=True))
    op.execute("SELECT * FROM no_such_table")
'''


def test_a_failing_revision_leaves_the_database_as_it_was(new_url, tmp_path):
    loc = _copy_scripts(tmp_path)
    (loc / "versions" / "0006_broken.py").write_text(FAILING)
    eng = _legacy_engine(new_url("old"))
    with pytest.raises(DBAPIError, match="no_such_table"):
        upgrade(eng, location=loc)
    assert current_revision(eng, loc) == "0005"  # 0004 and 0005 committed, each on its own; 0006 rolled back
    with eng.connect() as conn:
        assert "z" not in {c["name"] for c in sa.inspect(conn).get_columns("calib_calibration")}
    _check_legacy_data(eng)
    eng.dispose()


REBUILD = '''"""0006 rebuild: SQLite's way of changing a table (copy, drop, rename), on the parent of the versions."""

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"


def upgrade():
    with op.batch_alter_table("calib_calibration", recreate="always") as b:
        b.add_column(sa.Column("tags", sa.String(), server_default="", nullable=False))
'''


def test_sqlite_a_table_rebuilt_by_a_revision_keeps_the_rows_that_reference_it(tmp_path):
    """Dropping calib_calibration with foreign keys on would cascade to its versions (and be stopped by the
    frozen-delete trigger at the released one): the revisions run with foreign keys off, checked before commit."""
    loc = _copy_scripts(tmp_path)
    (loc / "versions" / "0006_rebuild.py").write_text(REBUILD)
    url = f"sqlite:///{tmp_path / 'old.sqlite3'}"
    eng = _legacy_engine(url)
    assert upgrade(eng, location=loc) == ["0004", "0005", "0006"]
    with eng.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1  # on again for the store's work
        assert conn.exec_driver_sql("PRAGMA foreign_key_check").all() == []
        assert conn.execute(text("SELECT COUNT(*) FROM calib_version")).scalar() == 2
    _check_legacy_data(eng)
    eng.dispose()


# ---------------------------------------------------------------------------- locking, refusals, indexes


def test_concurrent_upgrades_apply_each_revision_once(new_url):
    url = new_url("fresh")
    engines = [_engine(url) for _ in range(3)]
    barrier = threading.Barrier(len(engines))
    results: list[object] = []

    def start(engine):
        barrier.wait()
        try:
            results.append(upgrade(engine))
        except Exception as exc:  # noqa: BLE001 - asserted below
            results.append(exc)

    threads = [threading.Thread(target=start, args=(e,)) for e in engines]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    # each revision is applied exactly once, by whichever engine took its lock first; they may share the work
    assert not [r for r in results if isinstance(r, Exception)], results
    applied = [m for r in results for m in r]  # type: ignore[union-attr]
    assert sorted(applied) == [s.revision for s in revisions()], results
    for r in results:
        assert r == sorted(r), results  # each engine applies its share in order
    assert current_revision(engines[0]) == HEAD
    for e in engines:
        e.dispose()


def test_a_database_of_a_newer_release_is_refused_unchanged(new_url):
    eng = _engine(new_url("newer"))
    upgrade(eng)
    with eng.begin() as conn:
        conn.execute(text(f"UPDATE {VERSION_TABLE} SET version_num = '0099'"))
    with pytest.raises(SchemaError, match="0099.*does not know"):
        upgrade(eng)
    with pytest.raises(SchemaError, match="0099"):
        schema_state(eng)
    eng.dispose()


def test_records_that_cannot_be_upgraded_are_refused(new_url):
    eng = _engine(new_url("odd"))
    upgrade(eng, "0002")
    with eng.begin() as conn:
        conn.execute(text(f"DROP TABLE {VERSION_TABLE}"))
    with pytest.raises(SchemaError, match="revision is unknown"):  # the store's tables, no record of them
        upgrade(eng)
    with eng.begin() as conn:
        conn.execute(
            text(f"CREATE TABLE {LEGACY_TABLE} (version INTEGER PRIMARY KEY, name VARCHAR, applied_at VARCHAR)")
        )
        conn.execute(text(f"INSERT INTO {LEGACY_TABLE} VALUES (1, 'initial', ''), (3, 'auth', '')"))
    with pytest.raises(SchemaError, match=r"\[1, 3\]"):
        upgrade(eng)
    eng.dispose()


def test_the_audit_log_listing_by_actor_and_action_uses_the_0005_indexes(new_url):
    eng = _legacy_engine(new_url("old"))
    upgrade(eng)
    with eng.connect() as conn, conn.begin():
        for col, index in (("actor", "ix_audit_log_actor"), ("action", "ix_audit_log_action")):
            sql = f"SELECT id FROM audit_log WHERE {col} = 'admin' ORDER BY id DESC LIMIT 100"
            if store_db.is_sqlite(conn):
                plan = " ".join(str(r[-1]) for r in conn.exec_driver_sql(f"EXPLAIN QUERY PLAN {sql}"))
            else:  # three rows: the planner would scan; what matters is that the index can serve the query
                conn.exec_driver_sql("SET LOCAL enable_seqscan = off")
                plan = " ".join(str(r[0]) for r in conn.exec_driver_sql(f"EXPLAIN {sql}"))
            assert index in plan, plan
    eng.dispose()
