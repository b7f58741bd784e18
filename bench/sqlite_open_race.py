"""Engines opening a fresh SQLite database together: how many rounds have one fail (issue 12's contention class).

The failure needs CPU contention to show (CI, or this script beside a loaded machine): before the journal-mode
retry in ``calib_store.db``, 4 of 150 rounds of three engines had one fail with "database is locked" at
``PRAGMA journal_mode=WAL``; after it, 0 of 150.

    python bench/sqlite_open_race.py [--rounds N] [--engines K] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): 5 rounds.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
import traceback
from pathlib import Path

from calib_store.db import init_db, make_engine


def one_round(directory: Path, engines_n: int) -> list[str]:
    """Start ``engines_n`` engines on a fresh database at once; the tracebacks of those that failed."""
    url = f"sqlite:///{directory / 'fresh.sqlite3'}"
    engines = [make_engine(url) for _ in range(engines_n)]
    barrier = threading.Barrier(engines_n)
    failed: list[str] = []

    def start(engine) -> None:
        barrier.wait()
        try:
            init_db(engine)
        except Exception:  # noqa: BLE001 - counted
            failed.append(traceback.format_exc())

    threads = [threading.Thread(target=start, args=(e,)) for e in engines]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for e in engines:
        e.dispose()
    return failed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=150)
    ap.add_argument("--engines", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: 5 rounds")
    args = ap.parse_args()
    if args.smoke:
        args.rounds = 5
    t0 = time.perf_counter()
    bad = 0
    first = ""
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory() as d:
            failed = one_round(Path(d), args.engines)
        if failed:
            bad += 1
            first = first or failed[0]
    print(
        f"{bad} of {args.rounds} rounds had a failing engine ({args.engines} engines each), {time.perf_counter() - t0:.1f} s"
    )
    if first:
        print(first[-1500:])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
