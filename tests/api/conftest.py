"""Fixtures of the API tests: the real app on a fresh temporary SQLite database, signed in.

Sign-in is on, as in production: every client made here carries a real personal API token
(``Authorization: Bearer``) of a real account, by default ``ann`` with the admin role, made through the
store as ``shiftcal user add`` / ``shiftcal user token`` do.  :func:`signed_in` signs any started
TestClient in; :func:`token_for` makes further accounts for tests of roles.

A temporary *file* rather than ``sqlite://`` with ``StaticPool``: the app works from several threads at
once (request threads, the database thread pool, the sweep dispatcher), and a StaticPool engine hands
them all the same single connection, which SQLite does not allow to be used concurrently.  The file
database behaves as in production (WAL, one connection per thread) and is deleted after the test.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from backend.main import create_app
from backend.settings import Settings

HILL = "hill-10deg"
TEST_USER = "ann"


def token_for(app, name: str, role: str = "admin", *, scope: str | None = None, days: float = 1.0) -> str:
    """A new API token of account ``name`` (created with ``role`` if missing) on the app's database."""
    from datetime import timedelta

    from sqlmodel import Session

    from calib_store import accounts

    with Session(app.state.engine) as session:
        user = accounts.find_user(session, name) or accounts.create_user(session, name, role)
        secret, _ = accounts.issue_token(
            session, user, kind="api", scope=scope, lifetime=timedelta(days=days), label="pytest"
        )
    return secret


def signed_in(client: TestClient, name: str = TEST_USER, role: str = "admin") -> TestClient:
    """Sign a started TestClient in as ``name`` (a bearer token on every request); returns the client."""
    client.headers["Authorization"] = f"Bearer {token_for(client.app, name, role)}"
    return client


@contextmanager
def app_client(**settings) -> Iterator[TestClient]:
    """A TestClient (lifespan run) of a new app on its own temporary database."""
    with tempfile.TemporaryDirectory(prefix="shiftcal-api-test-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'test.sqlite3'}"
        # the per-user rate limits are raised: tests post faster than a person (test_auth_session tests them)
        opts = {
            "database_url": url,
            "warm_up": False,
            "sweep_workers": 0,
            "sim_processes": 0,
            "simulations_per_minute": 100_000,
            "sweeps_per_minute": 100_000,
        } | settings
        app = create_app(Settings(**opts))
        with TestClient(app) as client:
            yield signed_in(client)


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
