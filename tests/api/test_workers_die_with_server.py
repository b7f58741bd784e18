"""Sweep and simulation worker processes end with their server, even when it is killed with SIGKILL
(issue 12): a real uvicorn server running a sweep in worker processes is killed; its workers go."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path

import httpx
import pytest

from bench.hostile_probe import _descendants, start_server


@pytest.mark.slow
def test_workers_end_when_the_server_is_killed(tmp_path):
    proc, base = start_server(
        tmp_path,
        SHIFTCAL_SIM_PROCESSES="1",
        SHIFTCAL_SWEEP_WORKERS="2",
        PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH", "")]),
    )
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 180
        while httpx.get(f"{base}/api/health", timeout=10).json().get("simulator") != "ready":
            assert time.monotonic() < deadline, "simulation worker never became ready"
            time.sleep(0.5)
        from tests.api.test_contention_live import _token_on

        db_url = "sqlite:///" + str(tmp_path / "probe.sqlite3")
        auth = {"Authorization": f"Bearer {_token_on(db_url)}"}
        r = httpx.post(
            f"{base}/api/sweeps",
            timeout=30,
            headers=auth,
            json={
                "masses_kg": [6800, 14400, 22000, 30000],
                "peak_grades_deg": [2, 4, 6, 8, 10, 12],
                "strategies": ["baseline", "adaptive"],
            },
        )
        assert r.status_code == 202, r.text
        deadline = time.monotonic() + 60
        while len(kids := _descendants(proc.pid)) < 3:  # simulation worker, resource tracker, sweep workers
            assert time.monotonic() < deadline, kids
            time.sleep(0.5)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30
        while alive := [k for k in kids if Path(f"/proc/{k}").exists() and _state(k) != "Z"]:
            assert time.monotonic() < deadline, f"workers {alive} outlived their server"
            time.sleep(0.5)
    finally:
        if proc.poll() is None:
            proc.kill()
        for k in kids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(k, signal.SIGKILL)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (OSError, IndexError):
        return "Z"
