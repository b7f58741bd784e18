"""Speed of the calibration store with many versions (issue 5 targets).

Fills an SQLite file database (WAL, as in production) with one calibration of N versions (default
10,000) of the ``paper-default`` dataset, each version changing one cell, through the public API, then
times:

- ``create_version`` (one cell changed on the head): target <= 20 ms;
- ``diff_versions`` of two versions far apart and of neighbours: target <= 20 ms;
- ``list_versions`` of all N versions: target <= 50 ms.

Prints median and 95th percentile in ms and whether each target is met by the median (exit status 1 if not).
The store keeps a small cache of decoded versions and of version listings (versions are immutable); the
targets are measured as an editing session sees them, the "cold cache" rows clear the caches before every
call.  The diff of two random versions far apart misses the dataset cache (it holds 16 versions).

Usage: ``python bench/store_speed.py [--versions 10000] [--repeat 200] [--db PATH]``
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sqlmodel import Session  # noqa: E402

from calib_store.model import Dataset  # noqa: E402
from calib_store.store import (  # noqa: E402
    clear_caches,
    create_calibration,
    create_version,
    diff_versions,
    get_calibration,
    init_db,
    list_versions,
    make_engine,
)

TARGETS_MS = {"create_version": 20.0, "diff_versions": 20.0, "list_versions": 50.0}


def load_dataset() -> Dataset:
    """``paper-default`` from the controller side."""
    import backend.sim  # noqa: F401  (the TCU package imports the simulator's constants)
    from backend.tcu.defaults import paper_default_dataset

    return paper_default_dataset()


def editable_cells(ds: Dataset) -> list[tuple[str, tuple[int, ...], float, float]]:
    """(parameter, cell, lo, hi) of map and array cells that can be nudged within their limits."""
    out = []
    for p in ds.parameters.values():
        if p.derived or p.name.startswith("SHFT_"):
            continue
        if p.kind == "map":
            for iy, row in enumerate(p.values):
                for ix, v in enumerate(row):
                    out.append((p.name, (iy, ix), v, v))
        elif p.kind == "scalar":
            out.append((p.name, (), p.values, p.values))
    return out


def nudge(ds: Dataset, cells, rng: random.Random) -> dict:
    """A change of one cell by a small relative amount, kept within the hard limits."""
    name, cell, _, _ = rng.choice(cells)
    p = ds.parameters[name]
    if cell == ():
        v = p.values
        new = v * (1 + rng.uniform(-1e-3, 1e-3)) if v else 1e-3
        if p.min is not None:
            new = max(new, p.min)
        if p.max is not None:
            new = min(new, p.max)
        return {name: {"values": new}}
    rows = [list(r) for r in p.values]
    iy, ix = cell
    new = rows[iy][ix] + rng.uniform(-1e-4, 1e-4)
    if p.min is not None:
        new = max(new, p.min)
    if p.max is not None:
        new = min(new, p.max)
    rows[iy][ix] = new
    return {name: {"values": rows}}


def timed(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000.0)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--versions", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--db", type=Path, default=None, help="database file (default: a temporary file)")
    args = ap.parse_args(argv)

    tmp = tempfile.TemporaryDirectory()
    db = args.db or Path(tmp.name) / "bench.sqlite3"
    engine = make_engine(f"sqlite:///{db}")
    init_db(engine)
    rng = random.Random(0)
    ds = load_dataset()
    cells = editable_cells(ds)
    with Session(engine) as s:
        t0 = time.perf_counter()
        create_calibration(s, "bench", author="bench", message="seed", dataset=ds)
        head = 1
        current = ds
        while head < args.versions:
            changes = nudge(current, cells, rng)
            create_version(
                s, "bench", base_version=head, author=f"user{head % 7}", message=f"step {head}", changes=changes
            )
            for k, v in changes.items():
                current.parameters[k] = current.parameters[k].model_copy(update=v)
            head += 1
        fill_s = time.perf_counter() - t0
        n = get_calibration(s, "bench").head_version
        size_mb = db.stat().st_size / 1e6 + (
            db.with_name(db.name + "-wal").stat().st_size / 1e6 if db.with_name(db.name + "-wal").exists() else 0.0
        )
        print(
            f"filled {n} versions in {fill_s:.1f} s ({fill_s / max(n - 1, 1) * 1000:.2f} ms per version), "
            f"database {size_mb:.1f} MB"
        )

        def make_one():
            nonlocal head, current
            changes = nudge(current, cells, rng)
            create_version(s, "bench", base_version=head, author="bench", message="timed", changes=changes)
            for k, v in changes.items():
                current.parameters[k] = current.parameters[k].model_copy(update=v)
            head += 1

        def cold(fn):
            def run():
                clear_caches()
                fn()

            return run

        def far():
            diff_versions(s, "bench", rng.randint(1, n // 10), rng.randint(n - n // 10, n))

        results = {
            "create_version": timed(make_one, args.repeat),
            "diff_versions": timed(far, args.repeat),
            "list_versions": timed(lambda: list_versions(s, "bench"), max(args.repeat // 4, 5)),
        }
        extra = {
            "create_version (cold cache)": timed(cold(make_one), max(args.repeat // 4, 5)),
            "diff_versions (neighbours)": timed(lambda: diff_versions(s, "bench", n - 1, n), args.repeat),
            "list_versions (cold cache)": timed(cold(lambda: list_versions(s, "bench")), max(args.repeat // 10, 5)),
        }
        count = len(list_versions(s, "bench"))
    ok = True
    print(f"{'operation':<30}{'median ms':>10}{'p95 ms':>10}{'target ms':>11}  result (median)")
    for name, ms in results.items():
        med, p95 = statistics.median(ms), statistics.quantiles(ms, n=20)[18]
        passed = med <= TARGETS_MS[name]
        ok &= passed
        label = name if name != "list_versions" else f"list_versions ({count})"
        print(f"{label:<30}{med:>10.2f}{p95:>10.2f}{TARGETS_MS[name]:>11.0f}  {'ok' if passed else 'TOO SLOW'}")
    for label, ms in extra.items():
        print(f"{label:<30}{statistics.median(ms):>10.2f}{statistics.quantiles(ms, n=20)[18]:>10.2f}")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    engine.dispose()
    tmp.cleanup()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
