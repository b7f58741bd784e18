"""What sign-in costs per request: the same reads through the full app with a personal API token, with a
browser session cookie, and with sign-in off (the reference, measured in the same run), plus one password
sign-in (argon2id) and one audited write.

Prints ms per request and the ratio against sign-in off.  In-process (Starlette's TestClient), on a
temporary SQLite database, so that the figures are the app's own work, not the network's.

Usage::

    python bench/auth_overhead.py [--requests 300]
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


def _time(fn, n: int) -> float:
    """Median ms of ``fn`` over ``n`` calls (after 10 warm-up calls)."""
    for _ in range(10):
        fn()
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=300)
    args = ap.parse_args(argv)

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
            results["sign-in off (reference)"] = _time(lambda: c_off.get(url), args.requests)
            results["API token"] = _time(lambda: c_on.get(url, headers=bearer), args.requests)
            me = c_on.post("/api/auth/login", json={"name": "bench", "password": "bench-password"}).json()
            results["session cookie"] = _time(lambda: c_on.get(url), args.requests)
            b = TestClient(on, base_url="https://testserver")
            results["password sign-in (argon2id)"] = _time(
                lambda: b.post("/api/auth/login", json={"name": "bench", "password": "bench-password"}), 20
            )
            i = iter(range(10**6))
            c_on.post("/api/calibrations", json={"name": "bench-cal"}, headers={"X-CSRF-Token": me["csrf_token"]})
            results["audited write (new version)"] = _time(
                lambda: c_on.post(
                    "/api/calibrations/bench-cal/versions",
                    headers={"X-CSRF-Token": me["csrf_token"]},
                    json={
                        "base_version": c_on.get("/api/calibrations/bench-cal").json()["head_version"],
                        "message": f"bench {next(i)}",
                        "changes": {},
                    },
                ),
                30,
            )
            c_off.post("/api/calibrations", json={"name": "bench-cal"})
            j = iter(range(10**6))
            results["write with sign-in off"] = _time(
                lambda: c_off.post(
                    "/api/calibrations/bench-cal/versions",
                    json={
                        "base_version": c_off.get("/api/calibrations/bench-cal").json()["head_version"],
                        "message": f"bench {next(j)}",
                        "changes": {},
                    },
                ),
                30,
            )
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
