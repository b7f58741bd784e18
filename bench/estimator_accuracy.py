"""Accuracy of the mass and gradient estimators (issue 3, Figs. 6–8) against the plant truth.

Gradient errors count from the first time the mass estimate stays within ±2 % (``mod_max``,
``tab_max``) and, for the model gradient, also from the estimator's own convergence flag (``modflag``).

Prints one row per case × seed × condition (sensor noise ×1, ×2, and model mismatch: plant rolling
resistance ×1.2 and driveline efficiency −0.02 against the TCU's nominal calibration), then a
summary per condition, and the simulator's warm run time.

    python bench/estimator_accuracy.py [--seeds N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from backend.sim import simulate
from backend.sim.scenarios import get_scenario
from backend.sim.sensors import DEFAULT_SENSORS
from backend.sim.vehicle import PAPER_VEHICLE

MISMATCH_VEHICLE = PAPER_VEHICLE._replace(roll_coeff=PAPER_VEHICLE.roll_coeff * 1.2,
                                          driveline_eff=PAPER_VEHICLE.driveline_eff - 0.02)
CASES = [
    ("estimator-hill", 6800.0, None),
    ("estimator-hill", 14400.0, None),
    ("estimator-flat", 22000.0, None),
    ("estimator-hill", 10000.0, None),
    ("estimator-hill", 18000.0, None),
    ("estimator-hill", 22000.0, 0.12),
    ("hill-10deg", 22000.0, None),
]
CONDITIONS = {
    "noise x1": {},
    "noise x2": {"sensors": DEFAULT_SENSORS.scaled(2.0)},
    "mismatch": {"vehicle": MISMATCH_VEHICLE},
}


def _f(x, fmt):
    return "   -  " if x is None else format(x, fmt)


WIDE_MASSES_KG = (6800.0, 7500.0, 8500.0, 10000.0, 12000.0, 14400.0, 16000.0, 18000.0, 20000.0, 22000.0)
#: hill shapes beyond the paper's (grade breakpoints, s → sin α), full-pedal launch as in Fig. 5
WIDE_SHAPES = {
    "10deg in 10 s": ((0, 6, 16, 30, 40, 60), (0, 0, np.sin(np.radians(10)), np.sin(np.radians(10)), 0, 0)),
    "10deg in 7.5 s": ((0, 6, 13.5, 30, 37.5, 60), (0, 0, np.sin(np.radians(10)), np.sin(np.radians(10)), 0, 0)),
    "10deg in 5 s": ((0, 5, 10, 30, 35, 60), (0, 0, np.sin(np.radians(10)), np.sin(np.radians(10)), 0, 0)),
    "start on 5deg, 10deg": ((0, 10, 20, 40, 60), (np.sin(np.radians(5)), np.sin(np.radians(5)),
                                                   np.sin(np.radians(10)), np.sin(np.radians(10)), 0)),
    "rolling +6/-4/+8deg": ((0, 4, 10, 16, 22, 28, 34, 60),
                            tuple(np.sin(np.radians(d)) for d in (0, 0, 6, 6, -4, -4, 8, 8))),
}


def _row(ms: list[dict]) -> str:
    conv = np.array([m["mass_convergence_time_s"] if m["mass_convergence_time_s"] is not None else np.inf
                     for m in ms])
    gm = np.array([m["grade_error_model_max_sin"] for m in ms if m["grade_error_model_max_sin"] is not None])
    gt = np.array([m["grade_error_table_max_sin"] for m in ms if m["grade_error_table_max_sin"] is not None])
    rms = max((m["grade_error_model_rms_sin"] or 0.0) for m in ms)
    return (f"runs {len(ms):3d}  mass ±2 % within 3 s {int(np.sum(conv <= 3.0)):3d}  median {np.median(conv):5.2f} s "
            f"worst {np.max(conv):6.2f} s | model grad max {gm.max():.4f} (>0.010: {int(np.sum(gm > 0.010))}) "
            f"rms ≤ {rms:.4f} | table max {gt.max():.4f}")


def _wide(seeds: int) -> None:
    """Cases the paper does not have: ten masses on both estimator scenarios, and other hill shapes."""
    from backend.sim.scenarios import Scenario

    print()
    print("cases the paper does not have (noise x1; gradient errors from the mass convergence time)")
    for scn_id in ("estimator-hill", "estimator-flat"):
        ms = [simulate(scn_id, mass_kg=m, seed=s).summary["metrics"] for m in WIDE_MASSES_KG for s in range(seeds)]
        print(f"  {scn_id:22s} 6.8–22 t ×{len(WIDE_MASSES_KG)}: {_row(ms)}")
    for name, (t_s, g) in WIDE_SHAPES.items():
        ms = []
        for m in (8000.0, 14400.0, 22000.0):
            scn = Scenario.custom(duration_s=60.0, mass_kg=m, grade_t_s=t_s, grade_sin=[float(x) for x in g],
                                  pedal_t_s=(0.0, 1.0), pedal_pct=(0.0, 100.0), id="wide")
            ms.extend(simulate(scn, seed=s).summary["metrics"] for s in range(seeds))
        print(f"  {name:22s} 8/14.4/22 t : {_row(ms)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--no-wide", dest="wide", action="store_false",
                    help="skip the cases the paper does not have (other masses, hill shapes)")
    args = ap.parse_args()
    simulate("estimator-hill")  # compile / load the kernel
    hdr = (f"{'condition':9s} {'case':26s} {'seed':>4s} {'conv_s':>6s} {'flag_s':>6s} {'m_max%':>6s} "
           f"{'m_fin%':>6s} {'mod_max':>7s} {'mod_rms':>7s} {'modflag':>7s} {'tab_max':>7s} {'tab_rms':>7s}")
    print(hdr)
    print("-" * len(hdr))
    summary: dict[str, list[dict]] = {c: [] for c in CONDITIONS}
    for cond, kw in CONDITIONS.items():
        for scn_id, mass, peak in CASES:
            scn = get_scenario(scn_id)
            label = f"{scn_id}@{mass / 1000:.1f}t"
            if peak is not None:
                scn = scn.with_peak_grade(peak)
                label += f" pk{peak:.2f}"
            for seed in range(args.seeds):
                m = simulate(scn, mass_kg=mass, seed=seed, **kw).summary["metrics"]
                summary[cond].append(m)
                print(f"{cond:9s} {label:26s} {seed:4d} {_f(m['mass_convergence_time_s'], '6.2f')} "
                      f"{_f(m['mass_converged_flag_s'], '6.2f')} {_f(m['mass_error_max_pct'], '6.2f')} "
                      f"{_f(m['mass_error_final_pct'], '6.2f')} {_f(m['grade_error_model_max_sin'], '7.4f')} "
                      f"{_f(m['grade_error_model_rms_sin'], '7.4f')} "
                      f"{_f(m['grade_error_model_max_after_flag_sin'], '7.4f')} {_f(m['grade_error_table_max_sin'], '7.4f')} "
                      f"{_f(m['grade_error_table_rms_sin'], '7.4f')}")
    print()
    print("summary per condition (over all cases and seeds)")
    for cond, ms in summary.items():
        conv = [m["mass_convergence_time_s"] for m in ms]
        ok = [c for c in conv if c is not None]
        fin = np.abs([m["mass_error_final_pct"] for m in ms])

        def worst(key, ms=ms):
            v = [m[key] for m in ms if m[key] is not None]
            return max(v) if v else float("nan")

        print(f"  {cond:9s} converged (±2 %) {len(ok)}/{len(conv)} runs, within 3 s {sum(c <= 3.0 for c in ok)}, "
              f"median conv {np.median(ok) if ok else float('nan'):.2f} s; |final mass err| median {np.median(fin):.2f} % "
              f"max {fin.max():.2f} %; model grad max {worst('grade_error_model_max_sin'):.4f} "
              f"rms {worst('grade_error_model_rms_sin'):.4f} (max after the estimator's convergence flag "
              f"{worst('grade_error_model_max_after_flag_sin'):.4f}); table grad max {worst('grade_error_table_max_sin'):.4f} "
              f"rms {worst('grade_error_table_rms_sin'):.4f}")
    if args.wide:
        _wide(args.seeds)
    t0 = time.perf_counter()
    for _ in range(20):
        simulate("estimator-hill", mass_kg=14400.0)
    print(f"\nwarm simulate('estimator-hill') 60 s / 6,000 steps: {(time.perf_counter() - t0) / 20 * 1000:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
