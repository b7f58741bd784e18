"""The server says what it does while it starts and when it is ready (issue 16, point 8)."""

from __future__ import annotations

import logging
import time

from tests.api.conftest import app_client


def test_startup_steps_are_logged_until_ready(caplog):
    caplog.set_level(logging.INFO, logger="shiftcal")
    with app_client(warm_up=True) as client:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any("ShiftCal is ready" in r.getMessage() for r in caplog.records):
            time.sleep(0.1)
        assert client.get("/api/health").status_code == 200
    msgs = [r.getMessage() for r in caplog.records if r.name == "shiftcal"]
    steps = [m for m in msgs if m.startswith("start-up:")]
    assert any("opening the database" in m for m in steps), msgs
    assert any(m.startswith("start-up: database sqlite:///") and "ready" in m for m in steps), msgs
    assert any("starting the simulator" in m for m in steps), msgs
    ready = [m for m in steps if "ShiftCal is ready" in m]
    assert ready, msgs
    assert steps.index(ready[0]) == len(steps) - 1, "ready comes last"
