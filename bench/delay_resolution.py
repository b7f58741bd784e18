"""How finely the drives tell the torque-signal delay (issue 10, items 4 and 6): why ``shiftcal delay``
identifies it on the 10 ms grid and states σ = Δ/√12 (2.9 ms), and does not refine it below.

The relaunch after a load change needs the delay to about 1 ms (``bench/estimation_bound.py``: the
8 → 22 t relaunch's bound 3 s after moving is 1.2 % with the delay known, 1.5 % at σ 3 ms, 3.9 % at the
default's 20 ms). Since the plant and the TCU take delays between two steps (the torque read between
them), a delay can be searched on a 1 ms grid. For true delays on and off the step grid, three drives
per class and seeds 0–2, this prints where the filter's own likelihood — the sum over the moving
samples of ``ν²/S + ln S`` with the noise adaptation off — is smallest on a 1 ms grid, with and without
sensor noise, and what ``identify_torque_delay`` finds on the 10 ms grid:

- without noise, on ``stop-and-go`` (a torque that changes smoothly) the likelihood's minimum is the
  true delay: the alignment between two steps is right. On ``estimator-hill``, whose pedal steps,
  it is the step grid's 20 / 30 ms for 25 / 33 ms: a torque that steps within one sample cannot be
  placed between two samples;
- with noise, on ``estimator-hill`` the likelihood is nearly flat over ±4 ms (a few units of −2 ln L:
  σ of several ms per drive);
- with noise, on the speed-following ``stop-and-go`` it is sharp but biased toward a shorter delay
  (25 ms found as 20–21 ms): the driver answers the measured speed, so the torque it asks carries the
  speed sensor's noise, and the input is correlated with the output's noise (closed-loop
  identification). Its sharpness is that correlation, not information on the delay.

So no drive here gives the delay below the grid without bias, and the stated σ of the grid search is
the one that holds (its error stays within 1.6σ for delays between the grid points).

    python bench/delay_resolution.py [--seeds N]
"""

from __future__ import annotations

import argparse

import numpy as np

from backend.sim import simulate
from backend.tcu.calibration import default_calibration
from backend.tcu.delay_ident import identify_torque_delay
from backend.tcu.estimators import estimate_log
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS

TRUE_DELAYS_S = (0.02, 0.025, 0.028, 0.033)
SCENARIOS = ("estimator-hill", "stop-and-go")


def likelihood_argmin(log, true_s: float, half_width_s: float = 0.008) -> tuple[float, float]:
    """The calibrated delay (1 ms grid within ±``half_width_s`` of ``true_s``) with the smallest
    −2 ln L of the filter's speed innovations, and −2 ln L there minus at ``true_s``."""
    cal0 = default_calibration().estimator
    cands = np.round(np.arange(true_s - half_width_s, true_s + half_width_s + 1e-9, 0.001), 4)
    nll = []
    for d in cands:
        e = estimate_log(log, cal=cal0._replace(torque_delay_s=float(d), noise_adapt_s=0.0, torque_delay_std_s=0.0))
        mv = e["moving"] > 0
        nll.append(float(np.nansum(e["speed_innovation_nis"][mv] + np.log(e["speed_innovation_var"][mv]))))
    nll_a = np.asarray(nll)
    k = int(np.argmin(nll_a))
    at_true = nll_a[int(np.argmin(np.abs(cands - true_s)))]
    return float(cands[k]), float(nll_a[k] - at_true)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    print("likelihood minimum on a 1 ms grid, ms (and −2 ln L there minus at the true delay), per seed")
    print(f"{'true':>6s}  {'scenario':15s} {'noise off':>10s}   {'noise on':s}")
    for true_s in TRUE_DELAYS_S:
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        for scn in SCENARIOS:
            off, _ = likelihood_argmin(
                measurements_from_trace(simulate(scn, seed=0, noise=False, sensors=sens).trace), true_s
            )
            on = [
                likelihood_argmin(measurements_from_trace(simulate(scn, seed=s, sensors=sens).trace), true_s)
                for s in range(args.seeds)
            ]
            print(
                f"{true_s * 1000:5.0f}   {scn:15s} {off * 1000:8.0f}     "
                + "  ".join(f"{d * 1000:4.0f} ({dl:+6.1f})" for d, dl in on)
            )
    print("\nidentify_torque_delay (10 ms grid; estimator-hill, estimator-flat, stop-and-go, seed 0)")
    for true_s in TRUE_DELAYS_S:
        sens = DEFAULT_SENSORS._replace(torque_delay_s=true_s)
        logs = [
            measurements_from_trace(simulate(s, seed=0, sensors=sens).trace)
            for s in ("estimator-hill", "estimator-flat", "stop-and-go")
        ]
        r = identify_torque_delay(logs)
        err = abs(r.delay_s - true_s) / r.delay_std_s
        print(
            f"  true {true_s * 1000:4.0f} ms: {r.delay_s * 1000:4.0f} ± {r.delay_std_s * 1000:.1f} ms "
            f"(per log {', '.join(f'{d * 1000:.0f}' for d in r.per_log_delay_s)}), error {err:.1f}σ"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
