"""Energy per 100 km of baseline and adaptive on the shipped drive cycles at 6.8, 14.4 and 22 t, the share of
recovered energy on the descent, and the run time of the long cycles.

Run: ``python bench/energy_cycles.py [--smoke]``. The WHVC and C-WTVC tables are not shipped (see
``backend/sim/cycles.py``); the VECTO Urban and Regional delivery profiles of the 18 t class stand in.

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): the regional cycle at 14.4 t only, 3 and 1
timed runs instead of 15 and 5.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from backend.sim import simulate

CYCLES = ("vecto-urban-delivery", "vecto-regional-delivery")
MASSES_KG = (6_800.0, 14_400.0, 22_000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: one cycle, one mass, few timings")
    args = ap.parse_args()
    cycles, masses = (CYCLES[1:], MASSES_KG[1:2]) if args.smoke else (CYCLES, MASSES_KG)
    simulate("hill-10deg")  # load the compiled kernel
    print(
        f"{'cycle':26s} {'mass t':>6s} {'strategy':9s} {'kWh/100km':>9s} {'kWh/t·km':>9s} {'regen %':>7s} "
        f"{'shifts':>6s} {'v err rms':>9s} {'run s':>6s}"
    )
    for cyc in cycles:
        for mass in masses:
            for strategy in ("baseline", "adaptive"):
                t0 = time.perf_counter()
                r = simulate(cyc, strategy=strategy, mass_kg=mass)
                dt = time.perf_counter() - t0
                m = r.metrics
                print(
                    f"{cyc:26s} {mass / 1000:6.1f} {strategy:9s} {m['kwh_per_100km']:9.2f} {m['kwh_per_tkm']:9.4f} "
                    f"{100 * m['regen_share']:7.1f} {m['shift_count']:6d} {m['speed_error_rms_kmh']:9.2f} {dt:6.3f}"
                )
    for strategy in ("baseline", "adaptive"):
        r = simulate("downhill-40kmh", strategy=strategy)
        e = r.energy_j
        released = -e["potential_j"]
        recovered = -e["battery_charge_j"]
        print(
            f"downhill-40kmh 22 t {strategy:9s}: potential energy released {released / 3.6e6:.3f} kWh, "
            f"recovered into the cells {recovered / 3.6e6:.3f} kWh = {100 * recovered / released:.1f} %; "
            f"friction brake {e['brake_j'] / 3.6e6:.3f} kWh"
        )

    # speed: a 60 s run against the 1,676 s cycle (the same kernel; the ratio per step shows the cost per step
    # is flat). Wall and thread CPU time; ``bench/sim_speed.py`` measures an 1,800 s cycle and other revisions.
    def timed(scn, seeds):
        walls, cpus = [], []
        for seed in seeds:
            w0, c0 = time.perf_counter(), time.thread_time()
            simulate(scn, seed=seed)
            cpus.append(time.thread_time() - c0)
            walls.append(time.perf_counter() - w0)
        return statistics.median(walls), statistics.median(cpus)

    sw, sc = timed("hill-10deg", range(3 if args.smoke else 15))
    lw, lc = timed("vecto-regional-delivery", range(1 if args.smoke else 5))
    print(
        f"load {os.getloadavg()[0]:.2f}: 60 s hill-10deg {sw * 1e3:.2f} ms wall / {sc * 1e3:.2f} ms CPU (target ≤ 20 ms, "
        f"goal ≤ 5 ms); 1,676 s vecto-regional-delivery {lw:.3f} s wall / {lc:.3f} s CPU (an 1,800 s cycle ≤ 0.3 s: "
        f"{lw * 1800 / 1676:.3f} s / {lc * 1800 / 1676:.3f} s scaled); per step against the 60 s run: wall "
        f"{lw / 167_600 / (sw / 6000):.2f}, CPU {lc / 167_600 / (sc / 6000):.2f}"
    )


if __name__ == "__main__":
    main()
