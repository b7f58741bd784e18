"""How finely recorded drives tell the torque-signal delay (issue 10, items 4 and 6), and what
``shiftcal delay`` (``identify_torque_delay``) finds: its grid search on 10 ms, then its fine stage
between the grid's points.

Three parts, for true delays on and off the 10 ms step grid, seeds 0…N−1:

1. **The closed loop.** On ``stop-and-go``, where the likelihood (``Σ ν²/S + ln S`` over the moving
   samples, the filter's discrete tests off) is smallest on a 1 ms grid, for the default driver (who
   sees the speed through ``DriverParams.speed_lag_s`` = 0.3 s) and for the driver who answers the raw
   measured speed. The latter put the speed sensor's noise into the torque it asked, and the minimum
   fell 5 ms short (25 ms found as 20 ms in every seed): what the previous release took for a limit of
   the drives was this idealisation of the plant's driver.
2. **Launches.** The same likelihood on each launch's first 2 s alone, and without them. On
   ``stop-and-go``'s launches the filter's start from standstill favours a shorter delay (15–21 ms
   for 25 ms, 23–31 ms for 33 ms); on the pedal drives' launches it scatters (21–30 ms). Without the
   launches every drive gives 22–26 / 30–35 ms, which is why the fine stage leaves them out.
3. **identify_torque_delay** on three drives (``stop-and-go``, ``estimator-hill``, ``estimator-flat``):
   the grid's delay, the fine stage's delay with its stated σ, and the error in σ; and ``stop-and-go``
   alone.

    python bench/delay_resolution.py [--seeds N] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): seed 0, a true delay of 25 ms only.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from backend.sim import simulate
from backend.sim.driver import DEFAULT_DRIVER
from backend.tcu.calibration import default_calibration
from backend.tcu.delay_ident import after_launch_mask, identify_torque_delay, likelihood_runs, neg2_log_likelihood
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS

TRUE_DELAYS_S = (0.02, 0.025, 0.028, 0.033, 0.037)
DRIVES = ("stop-and-go", "estimator-hill", "estimator-flat")
CAL = default_calibration()


def likelihood_argmins(tr, true_s: float, half_width_s: float = 0.01) -> dict[str, float]:
    """Delay (1 ms grid within ±``half_width_s`` of ``true_s``) of the smallest −2 ln L of the smooth
    filter (``delay_ident.likelihood_runs``): over all moving samples, over each launch's first 2 s
    alone, and without them (the same samples for every candidate)."""
    cands = np.round(np.arange(true_s - half_width_s, true_s + half_width_s + 1e-9, 0.001), 4)
    runs, use = likelihood_runs(measurements_from_trace(tr), CAL.estimator, CAL.vehicle, cands, skip_launches=False)
    after = after_launch_mask(runs[0]["moving"] > 0, 0.01)
    return {
        name: float(cands[int(np.argmin(neg2_log_likelihood(runs, mask)))])
        for name, mask in (("all", use), ("launches", use & ~after), ("without", use & after))
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: one seed, one true delay")
    args = ap.parse_args()
    seeds = range(1 if args.smoke else args.seeds)
    true_delays = (0.025,) if args.smoke else TRUE_DELAYS_S
    robot = DEFAULT_DRIVER._replace(speed_lag_s=0.0)

    print("1. stop-and-go: likelihood minimum on a 1 ms grid, ms, per seed (noise on)")
    print(f"{'true':>6s}  {'driver, speed lag 0.3 s':26s} {'driver on the raw speed':s}")
    for true_s in true_delays:
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        human = [likelihood_argmins(simulate("stop-and-go", seed=s, sensors=sens).trace, true_s) for s in seeds]
        raw = [
            likelihood_argmins(simulate("stop-and-go", seed=s, sensors=sens, driver=robot).trace, true_s) for s in seeds
        ]
        print(
            f"{true_s * 1000:5.0f}   "
            + " ".join(f"{h['all'] * 1000:4.0f}" for h in human).ljust(27)
            + " ".join(f"{r['all'] * 1000:4.0f}" for r in raw)
        )

    print("\n2. each drive: minimum over the launches' first 2 s alone / without them, ms, per seed")
    for true_s in (0.025,) if args.smoke else (0.025, 0.033):
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        for scn in DRIVES:
            res = [likelihood_argmins(simulate(scn, seed=s, sensors=sens).trace, true_s) for s in seeds]
            print(
                f"  true {true_s * 1000:3.0f}  {scn:15s} launches "
                + " ".join(f"{r['launches'] * 1000:3.0f}" for r in res)
                + "   without "
                + " ".join(f"{r['without'] * 1000:3.0f}" for r in res)
            )

    print(
        "\n3. identify_torque_delay: three drives (stop-and-go, estimator-hill, estimator-flat), and stop-and-go alone"
    )
    zs, zs_one, errs = [], [], []
    for true_s in true_delays:
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        for s in seeds:
            logs = [measurements_from_trace(simulate(scn, seed=s, sensors=sens).trace) for scn in DRIVES]
            t0 = time.perf_counter()
            r = identify_torque_delay(logs)
            wall = time.perf_counter() - t0
            one = identify_torque_delay(logs[:1])
            z = (r.delay_s - true_s) / r.delay_std_s
            z1 = (one.delay_s - true_s) / one.delay_std_s
            zs.append(z)
            zs_one.append(z1)
            errs.append(abs(r.delay_s - true_s))
            print(
                f"  true {true_s * 1000:4.1f} seed {s}: grid {r.grid_delay_s * 1000:3.0f} → {r.delay_s * 1000:5.2f} "
                f"± {r.delay_std_s * 1000:4.2f} ms ({z:+5.2f}σ; per log "
                f"{', '.join(f'{d * 1000:.1f}' for d in r.per_log_delay_s)}) | stop-and-go alone "
                f"{one.delay_s * 1000:5.2f} ± {one.delay_std_s * 1000:4.2f} ms ({z1:+5.2f}σ) | {wall:.1f} s"
            )
    zs_a, zs1_a = np.asarray(zs), np.asarray(zs_one)
    print(
        f"  three drives: |error| max {max(errs) * 1000:.2f} ms, |z| max {np.max(np.abs(zs_a)):.2f}, "
        f"RMS z {np.sqrt(np.mean(zs_a**2)):.2f}, mean z {np.mean(zs_a):+.2f} ({len(zs)} cases); "
        f"stop-and-go alone: |z| max {np.max(np.abs(zs1_a)):.2f}, RMS z {np.sqrt(np.mean(zs1_a**2)):.2f}"
    )
    print(f"  the grid stage alone states {0.01 / np.sqrt(12.0) * 1000:.1f} ms (Δ/√12) for drives that agree")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
