"""A database from before accounts existed (schema 2 of the releases before Alembic): revision 0003 adds the
account and audit tables, 0004 gives the runs table its ``created_by`` column, old runs read with an empty one,
and the first start creates ``admin``."""

from __future__ import annotations

import sqlite3

from fastapi.testclient import TestClient

from backend.main import create_app
from backend.settings import Settings
from calib_store.db import LEGACY_TABLE, VERSION_TABLE, current_revision, head_revision, make_engine, upgrade
from calib_store.runs import SimulationRun, SimulationTrace, SweepJob
from calib_store.tables import table_of
from tests.api.conftest import HILL, signed_in


def test_pre_auth_database_is_upgraded_in_place(tmp_path):
    path = tmp_path / "old.sqlite3"
    url = f"sqlite:///{path}"
    engine = make_engine(url)
    upgrade(engine, "0002")  # the store's schema 2, recorded as those releases did; their run tables
    with engine.begin() as conn:
        conn.exec_driver_sql(f"DROP TABLE {VERSION_TABLE}")
        conn.exec_driver_sql(
            f"CREATE TABLE {LEGACY_TABLE} (version INTEGER PRIMARY KEY, name VARCHAR, applied_at VARCHAR)"
        )
        conn.exec_driver_sql(f"INSERT INTO {LEGACY_TABLE} VALUES (1, 'initial', ''), (2, 'shared_blobs', '')")
        for row in (SimulationRun, SimulationTrace, SweepJob):
            table_of(row).create(conn)
    engine.dispose()
    with sqlite3.connect(path) as con:  # the runs table as the release before accounts created it
        con.execute("ALTER TABLE simulation_run DROP COLUMN created_by")
        assert "created_by" not in {r[1] for r in con.execute("PRAGMA table_info(simulation_run)")}
        con.execute(
            "INSERT INTO simulation_run (created_at, scenario_id, calibration, version, calibration_hash, "
            "strategy, mass_kg, seed, noise, summary_json, trace_bytes, sim_version) VALUES "
            "('2026-01-01 00:00:00', 'hill-10deg', 'paper-default', 1, 'h', 'baseline', 22000, 0, 1, "
            "'{}', 0, 'old')"
        )
        assert {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE name LIKE 'auth_%'")} == set()

    app = create_app(Settings(database_url=url, warm_up=False, sweep_workers=0, sim_processes=0))
    with TestClient(app) as c:
        signed_in(c)
        assert current_revision(app.state.engine) == head_revision()
        runs = c.get("/api/simulations").json()
        assert [(r["calibration"], r["created_by"]) for r in runs] == [("paper-default", "")]
        new = c.post("/api/simulations", json={"scenario": HILL, "noise": False})
        assert new.status_code == 201 and new.json()["created_by"] == "ann"
        assert [u["name"] for u in c.get("/api/users").json()] == ["admin", "ann"]
