"""Speed of the fuzzy offset: compiled-map lookup against scikit-fuzzy, and the adaptive strategy's cost.

Prints
------
* one ``ControlSystemSimulation.compute()`` of the reference system (ms per call);
* one lookup of the compiled map ``FZY_OffsetMap``: the njit ``offset_kmh`` called from compiled code
  (ns per call, the cost inside the simulation loop) and called from Python (µs, with dispatch);
* the vectorised exact evaluation (µs per point) and the compilation of the map (s);
* a 60 s ``hill-10deg`` run, baseline against adaptive, once warm (ms per run, median of 30; the
  simulator's target is ≤ 20 ms per 60 s run);
* the sweep: 7 masses × 11 peak gradients × 2 strategies in this process and on 2 worker processes
  (spawn; the numba cache on disk makes a worker's start cheap), and the start-up of a 2-worker pool.

Run from the repository root: ``python bench/fuzzy_speed.py [--smoke]``.

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): a tenth of the calls, 3 runs per strategy,
a 2 × 2 sweep (the 2-worker pool still started).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# backend first: it points numba's cache at the directory keyed on the numeric core's sources before numba is
# imported. Imported after numba (as before), the kernel came from the in-tree __pycache__: compiled anew on
# a fresh clone (2 min of the smoke run) and, in a worked-on tree, possibly stale against its callees.
import backend  # noqa: E402, F401

# isort: split

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402
from skfuzzy import control as ctrl  # noqa: E402

from backend.sim.simulation import simulate  # noqa: E402
from backend.sim.sweep import sweep  # noqa: E402
from backend.tcu import adaptive, fuzzy  # noqa: E402
from backend.tcu.defaults import paper_default_dataset  # noqa: E402


@njit(cache=True)
def _lookup_loop(a, masses, grades):
    acc = 0.0
    for k in range(masses.size):
        acc += adaptive.offset_kmh(a, masses[k], grades[k])
    return acc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: fewer calls and runs, a 2 x 2 sweep")
    args = ap.parse_args()
    scale = 10 if args.smoke else 1
    n_runs = 3 if args.smoke else 30
    fs = fuzzy.default_fuzzy_system()
    rng = np.random.default_rng(0)
    m = rng.uniform(6800, 22000, 200_000 // scale)
    g = rng.uniform(0.0, 0.2, 200_000 // scale)

    sim = ctrl.ControlSystemSimulation(fuzzy.control_system(fs))
    fuzzy.compute_reference(sim, 14400.0, 0.1)
    n_ref = 300 // scale
    t0 = time.perf_counter()
    for k in range(n_ref):
        fuzzy.compute_reference(sim, m[k], g[k])
    t_ref = (time.perf_counter() - t0) / n_ref
    print(f"skfuzzy ControlSystemSimulation.compute(): {t_ref * 1e3:8.3f} ms per call")

    a = adaptive.from_dataset(paper_default_dataset())
    print(f"compiled map FZY_OffsetMap: {a.mass_axis_kg.size} mass × {a.grade_axis_sin.size} gradient points")
    _lookup_loop(a, m[:10], g[:10])
    t0 = time.perf_counter()
    _lookup_loop(a, m, g)
    t_njit = (time.perf_counter() - t0) / m.size
    print(
        f"map lookup offset_kmh, from compiled code: {t_njit * 1e9:8.1f} ns per call "
        f"({t_ref / t_njit:,.0f}× faster than compute())"
    )
    adaptive.offset_kmh(a, 14400.0, 0.1)
    t0 = time.perf_counter()
    n_py = 20_000 // scale
    for k in range(n_py):
        adaptive.offset_kmh(a, m[k], g[k])
    t_py = (time.perf_counter() - t0) / n_py
    print(f"map lookup offset_kmh, from Python:        {t_py * 1e6:8.2f} µs per call (dispatch overhead)")

    fuzzy.evaluate(fs, m[:100], g[:100])
    t0 = time.perf_counter()
    n_vec = 50_000 // scale
    fuzzy.evaluate(fs, m[:n_vec], g[:n_vec])
    t_vec = (time.perf_counter() - t0) / n_vec
    print(f"vectorised exact evaluation:                {t_vec * 1e6:8.2f} µs per point")
    t0 = time.perf_counter()
    fuzzy.compile_offset_map(fs)
    print(f"compile_offset_map (with its tolerance check): {time.perf_counter() - t0:6.2f} s")

    times = {}
    for strategy in ("baseline", "adaptive"):
        simulate("hill-10deg", strategy=strategy)
        runs = []
        for seed in range(n_runs):
            t0 = time.perf_counter()
            simulate("hill-10deg", strategy=strategy, seed=seed)
            runs.append(time.perf_counter() - t0)
        times[strategy] = statistics.median(runs)
        print(
            f"hill-10deg 60 s, {strategy:<8}: {times[strategy] * 1e3:7.2f} ms per run (median of {n_runs}, warm; "
            f"target ≤ 20 ms)"
        )
    print(f"adaptive strategy overhead: {(times['adaptive'] - times['baseline']) * 1e3:+.2f} ms per 60 s run")

    masses = np.linspace(6800, 22000, 2 if args.smoke else 7)
    grades = np.linspace(0, 10, 2 if args.smoke else 11)
    t0 = time.perf_counter()
    sweep([22000.0], [10.0], workers=2)
    print(f"sweep start-up, 2 spawn workers, 2 runs: {time.perf_counter() - t0:6.2f} s")
    r0 = sweep(masses, grades, workers=0)
    r2 = sweep(masses, grades, workers=2)
    print(
        f"sweep {masses.size} × {grades.size} × 2 = {len(r0.cells)} runs: in-process {r0.wall_s:6.2f} s, "
        f"2 workers {r2.wall_s:6.2f} s "
        f"(pool start included)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
