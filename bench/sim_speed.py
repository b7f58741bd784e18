"""Simulator speed: a warm 60 s hill-10deg run, a 1,800 s drive cycle, 100 independent runs on all cores,
a CLI process.

Targets: ≤ 20 ms per warm 6,000-step run in-process, goal ≤ 5 ms (issues 2, 10, 11); a 1,800 s cycle
≤ 0.3 s (issue 11); 100 runs ≤ 2 s on 2 cores; a whole ``shiftcal simulate`` process ≤ 2 s after its first
use; > 5 × NREL FASTSim 3.1's ~53,000 steps/s.

Every figure is printed as wall time and as the CPU time of the measuring thread (on a shared machine
the wall time includes waiting for a core; the load average is printed with it), and as a ratio against
a reference measured in the same run:

- the 1,800 s cycle against the 60 s run, per step (1.0: a step of the long run costs what a step of
  the short one does);
- a road given over distance against the same drive with its gradient over time: ``hill-10deg`` with its
  hill placed over distance where the truck meets it, and the 1,800 s cycle on a rolling route (±2 %,
  a breakpoint every 25 m) against the flat cycle (the gradient read at the truck's position each step);
- with ``--against REV`` (a git revision of this repository, e.g. ``main``), the same runs of that
  revision in a subprocess (its tree is exported to a temporary folder; its first call compiles its
  kernel), as the speed-up of this tree over it.

Run: ``python bench/sim_speed.py [--against main] [--quick] [--smoke]``

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): 3 and 1 timed runs per figure, 10 runs on
the pool, one timed CLI process.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

FASTSIM_STEPS_PER_S = 53_000
ROOT = Path(__file__).resolve().parents[1]
LONG_S = 1800.0


def _long_scenario():
    """The first 1,800 s of the shipped VECTO urban delivery cycle (the longest shipped cycle)."""
    from backend.sim.cycles import CYCLES, cycle_scenario, load_cycle

    t, v = load_cycle(CYCLES["vecto-urban-delivery"][0])
    keep = t <= LONG_S
    return cycle_scenario("urban-1800s", "first 1,800 s of VECTO urban delivery", "bench", t[keep], v[keep])


def _road_scenarios(long_scn):
    """``hill-10deg`` with its hill over distance (breakpoints where the baseline run is at the hill's time
    breakpoints), and the long cycle on a rolling route (±2 %, 25 m between breakpoints) over distance;
    ``None`` on a revision without roads over distance."""
    import numpy as np

    from backend.sim import get_scenario, simulate

    hill = get_scenario("hill-10deg")
    if not hasattr(hill, "with_grade_over_distance"):
        return None
    tr = simulate(hill, seed=0).trace
    x_at = np.interp(hill.grade.t_s, tr["t_s"], tr["distance_m"])
    keep = np.concatenate([[True], np.diff(x_at) > 1e-3])  # a standing start: one breakpoint per place
    hill_x = hill.with_grade_over_distance(x_at[keep], np.asarray(hill.grade.values)[keep])
    x_route = np.arange(0.0, 30_000.0, 25.0)
    route = long_scn.with_grade_over_distance(x_route, 0.02 * np.sin(2 * np.pi * x_route / 800.0))
    return hill_x, route


def _time(fn, repeat: int) -> tuple[float, float]:
    """Median wall and thread CPU time of ``fn()`` over ``repeat`` calls, s."""
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.thread_time()
        fn()
        cpus.append(time.thread_time() - c0)
        walls.append(time.perf_counter() - w0)
    return statistics.median(walls), statistics.median(cpus)


def measure(quick: bool = False, smoke: bool = False) -> dict[str, float]:
    """Median wall/CPU seconds of the 60 s run (both strategies) and the 1,800 s cycle (both strategies)."""
    from backend.sim import simulate

    long_scn = _long_scenario()
    simulate("hill-10deg")  # warm: load (or compile) the kernel
    simulate(long_scn, strategy="adaptive")
    out: dict[str, float] = {}
    n_short, n_long = (3, 1) if smoke else (15, 3) if quick else (60, 7)
    for strategy in ("baseline", "adaptive"):
        seeds = iter(range(10_000))
        out[f"short_{strategy}_wall"], out[f"short_{strategy}_cpu"] = _time(
            lambda s=strategy, it=seeds: simulate("hill-10deg", seed=next(it), strategy=s), n_short
        )
        out[f"long_{strategy}_wall"], out[f"long_{strategy}_cpu"] = _time(
            lambda s=strategy, it=seeds: simulate(long_scn, seed=next(it), strategy=s), n_long
        )
    roads = _road_scenarios(long_scn)
    if roads is not None:
        hill_x, route = roads
        simulate(hill_x)
        for strategy in ("baseline", "adaptive"):
            seeds = iter(range(10_000))
            out[f"short_road_{strategy}_wall"], out[f"short_road_{strategy}_cpu"] = _time(
                lambda s=strategy, it=seeds: simulate(hill_x, seed=next(it), strategy=s), n_short
            )
            out[f"long_road_{strategy}_wall"], out[f"long_road_{strategy}_cpu"] = _time(
                lambda s=strategy, it=seeds: simulate(route, seed=next(it), strategy=s), n_long
            )
    return out


def _measure_revision(rev: str, quick: bool, smoke: bool = False) -> dict[str, float]:
    """``measure()`` of the git revision ``rev``, in a subprocess on an exported copy of its tree."""
    with tempfile.TemporaryDirectory(prefix="shiftcal-bench-") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
        tar_path = Path(tmp) / "tree.tar"
        tar_path.write_bytes(archive)
        with tarfile.open(tar_path) as tar:
            tar.extractall(Path(tmp) / "tree", filter="data")
        env = dict(os.environ, PYTHONPATH=str(Path(tmp) / "tree"), NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child"] + (["--quick"] if quick else [])
        cmd += ["--smoke"] if smoke else []
        res = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env, cwd=str(Path(tmp) / "tree"))
        return json.loads(res.stdout.strip().splitlines()[-1])


def _batch(seeds: list[int]) -> int:
    from backend.sim import simulate

    for s in seeds:
        simulate("hill-10deg", seed=s, strategy="adaptive" if s % 2 else "baseline")
    return len(seeds)


def _report(m: dict[str, float], ref: dict[str, float] | None, rev: str | None) -> None:
    steps_short, steps_long = 6000, int(LONG_S / 0.01)
    for strategy in ("baseline", "adaptive"):
        sw, sc = m[f"short_{strategy}_wall"], m[f"short_{strategy}_cpu"]
        lw, lc = m[f"long_{strategy}_wall"], m[f"long_{strategy}_cpu"]
        print(
            f"60 s hill-10deg ({strategy:8s}): wall {sw * 1e3:6.2f} ms, CPU {sc * 1e3:6.2f} ms "
            f"(target ≤ 20 ms, goal ≤ 5 ms) → {steps_short / sc:,.0f} steps/CPU-s = "
            f"{steps_short / sc / FASTSIM_STEPS_PER_S:.1f}× FASTSim (target > 5×)"
        )
        print(
            f"1,800 s cycle   ({strategy:8s}): wall {lw * 1e3:6.1f} ms, CPU {lc * 1e3:6.1f} ms "
            f"(target ≤ 300 ms); per step against the 60 s run: wall {lw / steps_long / (sw / steps_short):.2f}, "
            f"CPU {lc / steps_long / (sc / steps_short):.2f}"
        )
        if f"short_road_{strategy}_cpu" in m:
            rc, rl = m[f"short_road_{strategy}_cpu"], m[f"long_road_{strategy}_cpu"]
            print(
                f"    road over distance ({strategy}): 60 s hill over distance CPU {rc * 1e3:.2f} ms = "
                f"{rc / sc:.3f}× the hill over time; 1,800 s cycle on a rolling route CPU {rl * 1e3:.1f} ms = "
                f"{rl / lc:.3f}× the flat cycle over time (wall {m[f'short_road_{strategy}_wall'] / sw:.3f}×, "
                f"{m[f'long_road_{strategy}_wall'] / lw:.3f}×)"
            )
        if ref is not None:
            print(
                f"    against {rev} measured in this run: 60 s CPU {ref[f'short_{strategy}_cpu'] * 1e3:.2f} ms "
                f"→ {ref[f'short_{strategy}_cpu'] / sc:.2f}× faster; 1,800 s CPU "
                f"{ref[f'long_{strategy}_cpu'] * 1e3:.1f} ms → {ref[f'long_{strategy}_cpu'] / lc:.2f}× faster "
                f"(wall {ref[f'short_{strategy}_wall'] / sw:.2f}×, {ref[f'long_{strategy}_wall'] / lw:.2f}×)"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", metavar="REV", help="also measure this git revision, in a subprocess")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, skip the pool and CLI figures")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: few repetitions of every figure")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.quick, args.smoke)))
        return
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    ref = _measure_revision(args.against, args.quick, args.smoke) if args.against else None
    m = measure(args.quick, args.smoke)
    _report(m, ref, args.against)
    if not args.quick:
        workers = os.cpu_count() or 2
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_batch, [[0]] * workers))  # start and warm the workers
            t0 = time.perf_counter()
            seeds = list(range(10 if args.smoke else 100))
            chunks = [seeds[i::workers] for i in range(workers)]
            n = sum(pool.map(_batch, chunks))
            wall = time.perf_counter() - t0
        print(f"{n} independent runs on {workers} processes: {wall:.3f} s (target ≤ 2 s for 100)")

        cmd = [sys.executable, "-m", "backend.cli", "simulate", "--scenario", "hill-10deg", "--json"]
        subprocess.run(cmd, capture_output=True, check=True)  # first use: fills caches
        walls = []
        for _ in range(1 if args.smoke else 5):
            t0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=True)
            walls.append(time.perf_counter() - t0)
        print(f"whole 'shiftcal simulate' process: median {statistics.median(walls):.3f} s (target ≤ 2 s)")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
