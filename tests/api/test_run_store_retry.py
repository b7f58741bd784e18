"""A finished simulation run is stored even when another writer holds the database longer than the busy
timeout (issue 12): the insert is retried instead of losing the computed run with a 500."""

from __future__ import annotations

import sqlite3
import threading
import time

from sqlmodel import Session, select

from backend.services.runner import SimulationService
from backend.services.schemas import SimulationRequest
from backend.tcu.defaults import paper_default_dataset
from calib_store.db import init_db, make_engine
from calib_store.errors import Busy
from calib_store.rows import retry_on_contention
from calib_store.runs import SimulationRun
from calib_store.store import seed_if_empty


def _hold_write_lock(path, seconds: float, started: threading.Event) -> None:
    raw = sqlite3.connect(path, isolation_level=None)
    raw.execute("BEGIN IMMEDIATE")
    started.set()
    time.sleep(seconds)
    raw.execute("ROLLBACK")
    raw.close()


def test_run_is_stored_after_a_lock_longer_than_the_busy_timeout(tmp_path):
    path = tmp_path / "busy.sqlite3"
    engine = make_engine(f"sqlite:///{path}", busy_timeout_ms=100)
    init_db(engine)
    with Session(engine) as s:
        seed_if_empty(s, paper_default_dataset())
    service = SimulationService(engine, max_queued=1, processes=0)
    request = SimulationRequest(scenario="hill-10deg")
    scenario, cal = service.prepare(request)
    from backend.services.runner import simulate_and_encode

    summary, blob, _ = simulate_and_encode(scenario, cal.tcu(), "baseline", None, 0, True)
    started = threading.Event()
    holder = threading.Thread(target=_hold_write_lock, args=(path, 1.5, started))
    holder.start()
    started.wait(5)
    t0 = time.monotonic()
    info = service.store(request, cal, summary, blob)  # waits out the lock: 15 busy timeouts
    waited = time.monotonic() - t0
    holder.join()
    with Session(engine) as s:
        assert [r.id for r in s.exec(select(SimulationRun)).all()] == [info.id]
    assert waited >= 1.0  # it really met the lock
    engine.dispose()


def test_contention_that_never_ends_is_busy_not_a_database_error(tmp_path):
    path = tmp_path / "stuck.sqlite3"
    engine = make_engine(f"sqlite:///{path}", busy_timeout_ms=50)
    init_db(engine)
    started = threading.Event()
    holder = threading.Thread(target=_hold_write_lock, args=(path, 2.0, started))
    holder.start()
    started.wait(5)

    def write():
        with engine.begin() as conn:
            conn.exec_driver_sql("CREATE TABLE t (x INTEGER)")

    try:
        retry_on_contention(write, attempts=3, first_wait_s=0.05)
    except Busy as exc:
        assert "busy" in exc.message and "SELECT" not in exc.message and "CREATE" not in exc.message
    else:
        raise AssertionError("the write should have stayed locked out")
    finally:
        holder.join()
        engine.dispose()
