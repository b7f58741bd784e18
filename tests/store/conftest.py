"""Fixtures of the calibration-store tests: a small but complete dataset and in-memory stores."""

from __future__ import annotations

import pytest
from store_fixtures import peak_offset_map, small_dataset

from calib_store.model import Dataset
from calib_store.store import create_calibration, init_db, make_engine
from tests.db_backends import BACKENDS, pg_test_url, worker_id


@pytest.fixture
def dataset() -> Dataset:
    return small_dataset()


@pytest.fixture(params=BACKENDS)
def engine(request):
    """A fresh store on SQLite (in memory) and on PostgreSQL (skipped when no server is reachable)."""
    url = "sqlite://" if request.param == "sqlite" else pg_test_url(worker_id(request))
    eng = make_engine(url)
    init_db(eng)
    yield eng
    eng.dispose()


@pytest.fixture
def session(engine):
    from sqlmodel import Session

    with Session(engine) as s:
        yield s


@pytest.fixture
def store(session, dataset):
    """A session on a store holding calibration ``cal`` at version 1 (the small dataset)."""
    create_calibration(session, "cal", author="alice", message="initial", dataset=dataset, derive=peak_offset_map)
    return session
