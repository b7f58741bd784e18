"""A database written by an older release: the app brings its calibrations up to date as new versions."""

from __future__ import annotations

import tempfile
from pathlib import Path

from fastapi.testclient import TestClient
from sqlmodel import Session

import backend.sim  # noqa: F401  (import order)
from backend.main import create_app, upgrade_changes
from backend.settings import Settings
from backend.tcu.defaults import paper_default_dataset
from calib_store import repository
from calib_store.db import init_db, make_engine
from tests.api.conftest import signed_in


def _old_release_dataset():
    ds = paper_default_dataset()
    del ds.parameters["SHFT_SpeedFilter_s"]  # a parameter this release introduced
    ds.parameters["SHFT_Up12_kmh"].values = [v + 1.0 for v in ds.parameters["SHFT_Up12_kmh"].values]
    return ds


def test_upgrade_changes_adds_only_what_is_missing_and_keeps_the_engineers_values():
    old = _old_release_dataset()
    changes = upgrade_changes(old, paper_default_dataset())
    assert list(changes) == ["SHFT_SpeedFilter_s"]
    assert changes["SHFT_SpeedFilter_s"]["values"] == paper_default_dataset().parameters["SHFT_SpeedFilter_s"].values
    assert upgrade_changes(paper_default_dataset(), paper_default_dataset()) == {}


def test_start_up_upgrades_an_old_database_as_a_new_version_and_runs_simulate():
    with tempfile.TemporaryDirectory(prefix="shiftcal-upgrade-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'old.sqlite3'}"
        engine = make_engine(url)
        init_db(engine)
        with Session(engine) as session:
            repository.seed_if_empty(session, _old_release_dataset(), name="truck-a")
        engine.dispose()
        app = create_app(Settings(database_url=url, warm_up=False, sweep_workers=0, sim_processes=0))
        with TestClient(app) as client:
            signed_in(client)
            versions = client.get("/api/calibrations/truck-a/versions").json()
            assert sorted(v["number"] for v in versions) == [1, 2]
            v2 = next(v for v in versions if v["number"] == 2)
            assert v2["author"] == "ShiftCal" and "SHFT_SpeedFilter_s" in v2["message"]
            ds1 = client.get("/api/calibrations/truck-a/versions/1").json()["dataset"]["parameters"]
            ds2 = client.get("/api/calibrations/truck-a/versions/2").json()["dataset"]["parameters"]
            assert "SHFT_SpeedFilter_s" not in ds1 and "SHFT_SpeedFilter_s" in ds2
            assert ds2["SHFT_Up12_kmh"]["values"] == ds1["SHFT_Up12_kmh"]["values"]  # the edit survives
            r = client.post("/api/simulations", json={"scenario": "hill-10deg", "calibration": "truck-a"})
            assert r.status_code == 201, r.text
            assert r.json()["version"] == 2
        # a second start finds nothing to do
        app = create_app(Settings(database_url=url, warm_up=False, sweep_workers=0, sim_processes=0))
        with TestClient(app) as client:
            signed_in(client)
            assert len(client.get("/api/calibrations/truck-a/versions").json()) == 2
