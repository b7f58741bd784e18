"""Writes never block each other (issue 12), against a live uvicorn server with real threads, on SQLite and on
PostgreSQL: while the largest allowed fuzzy system compiles, writes to other calibrations and the storing of a
simulation run all succeed, and finish before the compile does; a base version that moves during the compile
makes the fuzzy edit a 409 carrying the diff, with nothing written."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import httpx
import pytest

from bench.hostile_probe import fuzzy_system
from bench.live_server import live_server
from calib_store.validation import MAX_FUZZY_INPUT_SETS
from tests.db_backends import BACKENDS, pg_test_url, worker_id

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=BACKENDS)
def live(request, tmp_path_factory):
    """Base URL of a uvicorn server (``backend.main:app``) on a fresh database of each backend."""
    tmp = tmp_path_factory.mktemp(f"live-{request.param}")
    url = f"sqlite:///{tmp / 'live.sqlite3'}" if request.param == "sqlite" else pg_test_url(worker_id(request))
    env = dict(
        SHIFTCAL_DATABASE_URL=url,
        SHIFTCAL_WARM_UP="false",
        SHIFTCAL_SIM_PROCESSES="0",
        SHIFTCAL_SWEEP_WORKERS="0",
        SHIFTCAL_SIMULATIONS_PER_MINUTE="100000",
    )
    with live_server(env, cwd=tmp, log_path=tmp / "server.log") as (base, _):
        yield base, _token_on(url)


def _token_on(url: str) -> str:
    """A personal API token of a real admin account made on the server's database (``shiftcal user``'s way)."""
    from datetime import timedelta

    from sqlmodel import Session

    from calib_store import accounts
    from calib_store.db import make_engine

    engine = make_engine(url)
    try:
        with Session(engine) as session:
            user = accounts.find_user(session, "ann") or accounts.create_user(session, "ann", "admin")
            secret, _ = accounts.issue_token(session, user, kind="api", lifetime=timedelta(days=1), label="pytest")
    finally:
        engine.dispose()
    return secret


def _client(live) -> httpx.Client:
    base, token = live
    return httpx.Client(base_url=base, timeout=300, headers={"Authorization": f"Bearer {token}"})


def _head(c: httpx.Client, name: str) -> int:
    return c.get(f"/api/calibrations/{name}").json()["head_version"]


def _copy(c: httpx.Client, name: str) -> None:
    r = c.post(
        "/api/calibrations", json={"name": name, "author": "t", "from_calibration": "paper-default", "from_version": 1}
    )
    assert r.status_code == 201, r.text


def test_writes_to_other_calibrations_succeed_during_a_fuzzy_compile(live):
    with _client(live) as c:
        for n in ("w1", "w2", "w3", "fz"):  # fz: the fuzzy edit's copy (paper-default is read-only)
            _copy(c, n)
        up12 = c.get("/api/calibrations/w1/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]["values"]
        fz = fuzzy_system(MAX_FUZZY_INPUT_SETS)
        base = _head(c, "fz")
    done: dict[str, tuple[int, float, str]] = {}

    def call(label, method, url, body):
        with _client(live) as cl:
            r = cl.request(method, url, json=body)
            done[label] = (r.status_code, time.monotonic(), r.text[:300])

    fuzzy = threading.Thread(
        target=call,
        args=("fuzzy", "POST", "/api/calibrations/fz/versions", {"base_version": base, "author": "t", "fuzzy": fz}),
    )
    fuzzy.start()
    time.sleep(1.0)  # the compile is under way (it takes seconds)
    writers = []
    for k, n in enumerate(("w1", "w2", "w3")):
        values = [v + 0.5 * (k + 1) for v in up12]
        writers.append(
            threading.Thread(
                target=call,
                args=(
                    n,
                    "POST",
                    f"/api/calibrations/{n}/versions",
                    {"base_version": 1, "author": "t", "changes": {"SHFT_Up12_kmh": {"values": values}}},
                ),
            )
        )
    writers.append(
        threading.Thread(
            target=call,
            args=("run", "POST", "/api/simulations", {"scenario": "hill-10deg", "calibration": "w3", "version": 1}),
        )
    )
    for t in writers:
        t.start()
    for t in writers:
        t.join()
    fuzzy.join()
    assert done["fuzzy"][0] == 201, done["fuzzy"]
    for label in ("w1", "w2", "w3", "run"):
        assert done[label][0] == 201, (label, done[label])
    for label in ("w1", "w2", "w3"):  # none of them waited for the compile
        assert done[label][1] < done["fuzzy"][1], (label, done)


def test_a_base_that_moves_during_the_compile_is_a_conflict(live):
    with _client(live) as c:
        _copy(c, "moving")
        up12 = c.get("/api/calibrations/moving/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]["values"]
    fz = fuzzy_system(MAX_FUZZY_INPUT_SETS)
    out = {}

    def fuzzy_edit():
        with _client(live) as cl:
            out["fuzzy"] = cl.post(
                "/api/calibrations/moving/versions", json={"base_version": 1, "author": "t", "fuzzy": fz}
            )

    t = threading.Thread(target=fuzzy_edit)
    t.start()
    time.sleep(1.0)
    with _client(live) as c:
        r = c.post(
            "/api/calibrations/moving/versions",
            json={"base_version": 1, "author": "t", "changes": {"SHFT_Up12_kmh": {"values": [v + 1 for v in up12]}}},
        )
        assert r.status_code == 201, r.text
        t.join()
        r = out["fuzzy"]
        assert r.status_code == 409, r.text
        detail = r.json()["detail"]
        assert detail["head_version"] == 2
        assert [p["parameter"] for p in detail["diff"]["changed"]] == ["SHFT_Up12_kmh"]
        assert _head(c, "moving") == 2  # the fuzzy edit wrote nothing
