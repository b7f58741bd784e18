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

Each version is a real edit: one map cell or scalar moved within its hard limits (away from a limit it
sits on; 0/1 switches are left alone), so that the store never refuses one as changing nothing.

Usage: ``python bench/store_speed.py [--versions 10000] [--repeat 200] [--db PATH] [--smoke]``

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): 30 versions, 10 repeats; the targets are
printed but not judged (exit status 0).
"""

from __future__ import annotations

import argparse
import math
import os
import random
import re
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


#: a description that names what 0 and 1 select ("1: hold ...; 0: ...", ": 0 tables, 1 model")
_CHOICES = re.compile(r"(^|\W)[01]: |: 0 \w[^,]*, 1 \w")


def _is_switch(p) -> bool:
    """A 0/1 scalar that selects a behaviour (``MEST_HoldConverged``, ``GEST_Source``): nobody nudges it."""
    return (p.min, p.max) == (0.0, 1.0) and float(p.values).is_integer() and bool(_CHOICES.search(p.description))


def editable_cells(ds: Dataset) -> list[tuple[str, tuple[int, ...]]]:
    """(parameter, cell) of the map cells and scalars an engineer would nudge: not derived, not the shift
    curves (their order is checked), not a switch, and with room between the hard limits."""
    out: list[tuple[str, tuple[int, ...]]] = []
    for p in ds.parameters.values():
        if p.derived or p.name.startswith("SHFT_") or (p.min is not None and p.max is not None and p.min >= p.max):
            continue
        if p.kind == "map":
            out += [(p.name, (iy, ix)) for iy, row in enumerate(p.values) for ix in range(len(row))]
        elif p.kind == "scalar" and not _is_switch(p):
            out.append((p.name, ()))
    return out


def _moved(v: float, lo: float | None, hi: float | None, step: float) -> float:
    """``v`` moved by ``step`` (or ``-step`` where that would leave the hard limits), never ``v`` itself."""
    lo = -math.inf if lo is None else lo
    hi = math.inf if hi is None else hi
    for new in (v + step, v - step, (v + hi) / 2 if v < hi else (v + lo) / 2):
        if lo <= new <= hi and new != v:
            return new
    raise AssertionError(f"no room to move {v} within [{lo}, {hi}]")


def nudge(ds: Dataset, cells, rng: random.Random) -> dict:
    """A real change of one cell by a small random amount within the hard limits (an edit that changes
    nothing is refused by the store with ``NoChange``: a value at a limit is moved away from it)."""
    name, cell = rng.choice(cells)
    p = ds.parameters[name]
    sign = rng.choice((-1.0, 1.0))
    if cell == ():
        v = p.values
        return {name: {"values": _moved(v, p.min, p.max, sign * rng.uniform(0.5e-3, 1e-3) * (abs(v) or 1.0))}}
    rows = [list(r) for r in p.values]
    iy, ix = cell
    rows[iy][ix] = _moved(rows[iy][ix], p.min, p.max, sign * rng.uniform(0.5e-4, 1e-4))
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
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: 30 versions, targets not judged")
    args = ap.parse_args(argv)
    if args.smoke:
        args.versions, args.repeat = 30, 10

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
    if args.smoke:
        print("targets not judged at the smoke size")
        return 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
