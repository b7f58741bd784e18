"""A database from before accounts existed: migration 3 adds the account and audit tables, the runs table gets
its ``created_by`` column, old runs read with an empty one, and the first start creates ``admin``."""

from __future__ import annotations

import sqlite3

from fastapi.testclient import TestClient

from backend.main import create_app
from backend.settings import Settings
from calib_store.db import available_migrations, init_db, make_engine, schema_version
from tests.api.conftest import HILL, signed_in


def test_pre_auth_database_is_upgraded_in_place(tmp_path):
    path = tmp_path / "old.sqlite3"
    url = f"sqlite:///{path}"
    engine = make_engine(url)
    init_db(engine, [m for m in available_migrations() if m[0] <= 2])  # the schema before this release
    engine.dispose()
    with sqlite3.connect(path) as con:  # the runs table as the previous release created it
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
        assert schema_version(app.state.engine) == len(available_migrations())
        runs = c.get("/api/simulations").json()
        assert [(r["calibration"], r["created_by"]) for r in runs] == [("paper-default", "")]
        new = c.post("/api/simulations", json={"scenario": HILL, "noise": False})
        assert new.status_code == 201 and new.json()["created_by"] == "ann"
        assert [u["name"] for u in c.get("/api/users").json()] == ["admin", "ann"]
