"""What sign-in costs per request: the same reads through the full app with a personal API token, with a
browser session cookie, and with sign-in off (the reference, measured in the same run), plus one password
sign-in (argon2id) and one audited write.

Prints ms per request and the ratio against sign-in off.  In-process (Starlette's TestClient), on a
temporary SQLite database, so that the figures are the app's own work, not the network's.

Every request's status is checked (a bench that timed refusals would measure the wrong thing): the writes
are real edits, one scalar moved per version (an empty change is refused as changing nothing, 422).

Usage::

    python bench/auth_overhead.py [--requests 300] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): 10 reads, 3 sign-ins, 5 writes each, after
2 warm-up calls.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from datetime import timedelta
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _time(fn, n: int, status: int, warm_up: int = 10) -> float:
    """Median ms of ``fn`` (a request) over ``n`` calls, after ``warm_up`` calls; each must answer ``status``."""
    out = []
    for k in range(warm_up + n):
        t0 = time.perf_counter()
        r = fn()
        ms = (time.perf_counter() - t0) * 1e3
        if r.status_code != status:
            raise SystemExit(
                f"auth_overhead: {r.request.method} {r.request.url.path}: {r.status_code}, not {status}: {r.text[:300]}"
            )
        if k >= warm_up:
            out.append(ms)
    return statistics.median(out)


def _edit(client, name: str, k: int, headers: dict | None = None):
    """A new version of ``name`` moving ``VEH_MassUnloaded_kg`` to 6,800 + k/1000 kg (the head read first)."""
    head = client.get(f"/api/calibrations/{name}").json()["head_version"]
    return client.post(
        f"/api/calibrations/{name}/versions",
        headers=headers or {},
        json={
            "base_version": head,
            "message": f"bench {k}",
            "changes": {"VEH_MassUnloaded_kg": {"values": 6800.0 + (k + 1) / 1000}},
        },
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: a few requests of each kind")
    args = ap.parse_args(argv)
    n_reads, n_logins, n_writes, warm = (10, 3, 5, 2) if args.smoke else (args.requests, 20, 30, 10)

    from fastapi.testclient import TestClient
    from sqlmodel import Session

    from backend.main import create_app
    from backend.services.auth import hash_password
    from backend.settings import Settings
    from calib_store import accounts

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        common = dict(warm_up=False, sweep_workers=0, sim_processes=0)
        off = create_app(Settings(database_url=f"sqlite:///{Path(tmp) / 'off.db'}", auth="off", **common))
        on = create_app(
            Settings(database_url=f"sqlite:///{Path(tmp) / 'on.db'}", admin_password="bench-password", **common)
        )
        with TestClient(off) as c_off, TestClient(on, base_url="https://testserver") as c_on:
            with Session(on.state.engine) as s:
                user = accounts.create_user(s, "bench", "engineer", password_hash=hash_password("bench-password"))
                token, _ = accounts.issue_token(s, user, lifetime=timedelta(days=1))
            bearer = {"Authorization": f"Bearer {token}"}
            url = "/api/calibrations/paper-default"
            results["sign-in off (reference)"] = _time(lambda: c_off.get(url), n_reads, 200, warm)
            results["API token"] = _time(lambda: c_on.get(url, headers=bearer), n_reads, 200, warm)
            login = c_on.post("/api/auth/login", json={"name": "bench", "password": "bench-password"})
            assert login.status_code == 200, login.text
            me = login.json()
            results["session cookie"] = _time(lambda: c_on.get(url), n_reads, 200, warm)
            b = TestClient(on, base_url="https://testserver")
            results["password sign-in (argon2id)"] = _time(
                lambda: b.post("/api/auth/login", json={"name": "bench", "password": "bench-password"}),
                n_logins,
                200,
                min(warm, 2),
            )
            csrf = {"X-CSRF-Token": me["csrf_token"]}
            r = c_on.post("/api/calibrations", json={"name": "bench-cal"}, headers=csrf)
            assert r.status_code == 201, r.text
            i = iter(range(10**6))
            results["audited write (new version)"] = _time(
                lambda: _edit(c_on, "bench-cal", next(i), csrf), n_writes, 201, warm
            )
            r = c_off.post("/api/calibrations", json={"name": "bench-cal"})
            assert r.status_code == 201, r.text
            j = iter(range(10**6))
            results["write with sign-in off"] = _time(lambda: _edit(c_off, "bench-cal", next(j)), n_writes, 201, warm)
    ref = results["sign-in off (reference)"]
    wref = results["write with sign-in off"]
    print(f"{'GET ' + '/api/calibrations/paper-default':<44} median ms   ratio")
    for k in ("sign-in off (reference)", "API token", "session cookie"):
        print(f"  {k:<42} {results[k]:8.2f}   {results[k] / ref:5.2f}x")
    print(
        f"  {'password sign-in (argon2id)':<42} {results['password sign-in (argon2id)']:8.2f}   "
        f"{results['password sign-in (argon2id)'] / ref:5.1f}x"
    )
    print(f"{'POST versions (GET head + POST)':<44}")
    print(f"  {'write with sign-in off (reference)':<42} {wref:8.2f}   1.00x")
    print(
        f"  {'audited write with session + CSRF':<42} {results['audited write (new version)']:8.2f}   "
        f"{results['audited write (new version)'] / wref:5.2f}x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
