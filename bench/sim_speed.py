"""Simulator speed: one warm 60 s hill-10deg run, 100 independent runs on all cores, a CLI process.

Targets (issue 2): ≤ 20 ms per warm 6,000-step run in-process; 100 runs ≤ 2 s on 2 cores; a whole
``shiftcal simulate`` process ≤ 2 s after its first use; > 5 × NREL FASTSim 3.1's ~53,000 steps/s.

Run: ``python bench/sim_speed.py``
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor

FASTSIM_STEPS_PER_S = 53_000


def _one(seed: int) -> float:
    from backend.sim import simulate

    t0 = time.perf_counter()
    simulate("hill-10deg", seed=seed)
    return time.perf_counter() - t0


def _batch(seeds: list[int]) -> int:
    from backend.sim import simulate

    for s in seeds:
        simulate("hill-10deg", seed=s, strategy="adaptive" if s % 2 else "baseline")
    return len(seeds)


def main() -> None:
    from backend.sim import simulate

    simulate("hill-10deg")  # warm: load the compiled kernel
    for strategy in ("baseline", "adaptive"):
        times = []
        for seed in range(60):
            t0 = time.perf_counter()
            simulate("hill-10deg", seed=seed, strategy=strategy)
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        print(
            f"single 60 s hill-10deg run ({strategy:8s}): median {med * 1e3:6.2f} ms, "
            f"min {min(times) * 1e3:6.2f} ms  (target ≤ 20 ms) → {6000 / med:,.0f} steps/s "
            f"= {6000 / med / FASTSIM_STEPS_PER_S:.1f}× FASTSim (target > 5×)"
        )

    workers = os.cpu_count() or 2
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_batch, [[0]] * workers))  # start and warm the workers
        t0 = time.perf_counter()
        seeds = list(range(100))
        chunks = [seeds[i::workers] for i in range(workers)]
        n = sum(pool.map(_batch, chunks))
        wall = time.perf_counter() - t0
    print(f"{n} independent runs on {workers} processes: {wall:.3f} s (target ≤ 2 s)")

    cmd = [sys.executable, "-m", "backend.cli", "simulate", "--scenario", "hill-10deg", "--json"]
    subprocess.run(cmd, capture_output=True, check=True)  # first use: fills caches
    walls = []
    for _ in range(5):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True)
        walls.append(time.perf_counter() - t0)
    print(f"whole 'shiftcal simulate' process: median {statistics.median(walls):.3f} s (target ≤ 2 s)")


if __name__ == "__main__":
    main()
