"""Fixtures of the API tests: the real app on a fresh in-memory SQLite database (StaticPool)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from fastapi.testclient import TestClient

from backend.main import create_app
from backend.settings import Settings
from calib_store.db import make_engine

HILL = "hill-10deg"


@contextmanager
def app_client(**settings) -> Iterator[TestClient]:
    """A TestClient (lifespan run) of a new app on its own in-memory database."""
    opts = {"database_url": "sqlite://", "warm_up": False, "sweep_workers": 0} | settings
    engine = make_engine("sqlite://")
    app = create_app(Settings(**opts), engine=engine)
    with TestClient(app) as client:
        yield client
    engine.dispose()


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    """One app per test module (runs accumulate within the module)."""
    with app_client() as c:
        yield c


@pytest.fixture
def fresh_client() -> Iterator[TestClient]:
    """One app per test."""
    with app_client() as c:
        yield c


def post_run(client: TestClient, **body) -> dict:
    """POST /api/simulations, asserting 201; the RunInfo."""
    body = {"scenario": HILL} | body
    r = client.post("/api/simulations", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def detail_message(response) -> str:
    """The readable message of an error answer (``detail`` string or ``detail.message``)."""
    d = response.json()["detail"]
    return d if isinstance(d, str) else d["message"]
