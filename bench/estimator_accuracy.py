"""Accuracy of the mass and gradient estimators per class of launch and drive (issues 3 and 10).

For every class × mass × seed it prints: the time from moving to a lasting ±2 % mass (``t2%``), when
the mass is first published (``pub_s``), the final mass error, the largest published mass error,
the published gradient's largest and RMS error (what the trace shows: NaN, "not yet known", is not
counted), the largest published gradient error before the mass had converged to ±2 % (``pre``), the
share of the moving time with a published gradient, and for load changes the re-learning time and the
largest published mass error from the relaunch on (``m_aft%``).
Then a summary per class, and the simulator's warm run time against a bare kernel reference.

    python bench/estimator_accuracy.py [--seeds N] [--quick] [--only TEXT]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

MISMATCH_VEHICLE = PAPER_VEHICLE._replace(
    roll_coeff=PAPER_VEHICLE.roll_coeff * 1.2, driveline_eff=PAPER_VEHICLE.driveline_eff - 0.02
)
SIN3 = float(np.sin(np.radians(-3.0)))


def _gentle(m):
    return Scenario.custom(
        duration_s=30.0,
        mass_kg=m,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        pedal_t_s=(0.0, 5.0, 12.0),
        pedal_pct=(0.0, 20.0, 80.0),
        id="gentle-flat",
    )


def _braking(m):
    return Scenario.custom(
        duration_s=50.0,
        mass_kg=m,
        grade_t_s=(0, 12, 16),
        grade_sin=(0, 0, SIN3),
        pedal_t_s=(0, 1, 12, 13),
        pedal_pct=(0, 60, 60, 0),
        brake_t_s=(0, 20, 20.3, 22, 22.3, 30, 30.3, 31, 31.3, 40, 40.3, 43, 43.3),
        brake_pct=(0, 0, 12, 12, 0, 0, 20, 20, 0, 0, 8, 8, 0),
        id="brake-dabs-3deg",
    )


def _pedal_change(m):
    """Cruise, then tip-in / back-out of the pedal on the flat (changes of force while driving)."""
    return Scenario.custom(
        duration_s=60.0,
        mass_kg=m,
        grade_t_s=(0.0,),
        grade_sin=(0.0,),
        pedal_t_s=(0, 3, 20, 20.5, 30, 30.5, 40, 40.5),
        pedal_pct=(0, 25, 25, 70, 70, 20, 20, 60),
        id="pedal-changes",
    )


def _load_change(m0, m1, grade_t_s=(0.0,), grade_sin=(0.0,), tag=""):
    """Braked stop at 27 s, the load changes at 37 s (the TCU is not told), relaunch at 47 s."""

    def make(_m):
        return Scenario.custom(
            duration_s=75.0,
            mass_kg=m0,
            grade_t_s=grade_t_s,
            grade_sin=grade_sin,
            target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 61.0, 75.0),
            target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
            load_changes=((37.0, m1),),
            id=f"lc{tag}-{m0 / 1000:.0f}-{m1 / 1000:.0f}",
        )

    return make


CLASSES = {
    "paper estimator cases (Figs. 6-8)": [
        ("estimator-hill", 6800.0, {}),
        ("estimator-hill", 14400.0, {}),
        ("estimator-flat", 22000.0, {}),
    ],
    "hill-10deg, gentle pedal (Fig. 14)": [
        ("hill-10deg", m, {"strategy": "adaptive"}) for m in (6800.0, 14400.0, 22000.0)
    ],
    "gentle pedal launch, flat": [(_gentle, m, {}) for m in (8000.0, 12500.0, 19000.0)],
    "pedal changes while cruising": [(_pedal_change, m, {}) for m in (8000.0, 14400.0, 22000.0)],
    "driver launch: stop-and-go": [("stop-and-go", m, {}) for m in (6800.0, 14400.0, 22000.0)],
    "driver launch: hill held at 40 km/h": [("hill-40kmh", m, {}) for m in (6800.0, 14400.0, 22000.0)],
    "braking on -3 deg with brake dabs": [(_braking, m, {}) for m in (8000.0, 14400.0, 22000.0)],
    "load change at a stop (delivery 22->8 t, pick-up 8->22 t)": [
        ("delivery-stop", None, {}),
        ("pickup-stop", None, {}),
    ],
    "load change at a stop on a 5 % grade and after braking onto a 3 % ramp": [
        (_load_change(22000.0, 8000.0, (0.0,), (0.05,), "-g5"), 8000.0, {}),
        (_load_change(8000.0, 22000.0, (0.0,), (0.05,), "-g5"), 22000.0, {}),
        (_load_change(22000.0, 8000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03), "-ramp"), 8000.0, {}),
        (_load_change(8000.0, 22000.0, (0.0, 21.0, 26.0), (0.0, 0.0, 0.03), "-ramp"), 22000.0, {}),
    ],
    "torque delay 30 ms (calibrated 20 ms), paper cases": [
        (s, m, {"sensors": DEFAULT_SENSORS._replace(torque_delay_s=0.03)})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
    "noise x2, paper cases": [
        (s, m, {"sensors": DEFAULT_SENSORS.scaled(2.0)})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
    "model mismatch (f x1.2, eta -0.02), paper cases": [
        (s, m, {"vehicle": MISMATCH_VEHICLE})
        for s, m in (("estimator-hill", 6800.0), ("estimator-hill", 14400.0), ("estimator-flat", 22000.0))
    ],
}


def _f(x, fmt):
    return "    -  " if x is None else format(x, fmt)


def _pre_convergence_error(tr, conv_s):
    """Largest published gradient error before the mass converged to ±2 % (None: nothing published)."""
    t = tr["t_s"]
    sel = tr["grade_sin_est_valid"] > 0
    if conv_s is not None:
        sel &= t < conv_s
    if not sel.any():
        return None
    return float(np.max(np.abs(tr["grade_sin_est"][sel] - tr["grade_sin"][sel])))


def _published_after_relaunch(tr):
    """Largest published mass error (%) from the relaunch after the last load change (None: no change
    or nothing published after it)."""
    m = tr["mass_kg"]
    ch = np.nonzero(np.diff(m) != 0)[0]
    if ch.size == 0:
        return None
    c = int(ch[-1]) + 1
    moving = np.nonzero(tr["speed_kmh"][c:] > 0.5)[0]
    if moving.size == 0:
        return None
    sel = np.zeros(m.size, dtype=bool)
    sel[c + int(moving[0]) :] = True
    sel &= tr["mass_est_valid"] > 0
    if not sel.any():
        return None
    return float(np.max(np.abs(tr["mass_est_kg"][sel] - m[sel]) / m[sel]) * 100.0)


def run_case(scn, mass, kw, seed):
    scenario = scn(mass) if callable(scn) else scn
    r = simulate(scenario, mass_kg=None if callable(scn) else mass, seed=seed, **kw)
    m, tr = r.metrics, r.trace
    return {
        "t2": m["mass_time_to_2pct_after_moving_s"],
        "pub": m["mass_valid_from_s"],
        "mfin": m["mass_error_final_pct"],
        "mpub": m["mass_error_published_max_pct"],
        "gmax": m["grade_error_published_max_sin"],
        "grms": m["grade_error_published_rms_sin"],
        "pre": _pre_convergence_error(tr, m["mass_convergence_time_s"]),
        "share": m["grade_valid_share"],
        "relearn": (m.get("mass_relearn_s") or [None])[0],
        "m_aft": _published_after_relaunch(tr),
        "label": r.summary["scenario"],
        "mass": r.summary["mass_kg"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="paper cases and hill-10deg only")
    ap.add_argument("--only", default="", help="classes whose name contains this text only (e.g. 'load change')")
    args = ap.parse_args()
    simulate("estimator-hill")  # compile / load the kernel
    hdr = (
        f"{'case':24s} {'seed':>4s} {'t2%':>6s} {'pub_s':>6s} {'m_fin%':>6s} {'m_pub%':>6s} {'g_max':>7s} "
        f"{'g_rms':>7s} {'pre':>7s} {'share':>5s} {'relearn':>7s} {'m_aft%':>6s}"
    )
    summaries = []
    for cls, cases in CLASSES.items():
        if args.quick and not cls.startswith(("paper", "hill-10deg")):
            continue
        if args.only and args.only not in cls:
            continue
        print(f"\n## {cls}\n{hdr}")
        rows = []
        for scn, mass, kw in cases:
            for seed in range(args.seeds):
                row = run_case(scn, mass, kw, seed)
                rows.append(row)
                print(
                    f"{row['label'][:16] + '@' + format(row['mass'] / 1000, '.1f') + 't':24s} {seed:4d} "
                    f"{_f(row['t2'], '6.2f')} {_f(row['pub'], '6.2f')} {_f(row['mfin'], '6.2f')} "
                    f"{_f(row['mpub'], '6.2f')} {_f(row['gmax'], '7.4f')} {_f(row['grms'], '7.4f')} "
                    f"{_f(row['pre'], '7.4f')} {_f(row['share'], '5.2f')} {_f(row['relearn'], '7.2f')} "
                    f"{_f(row['m_aft'], '6.2f')}"
                )
        summaries.append((cls, rows))
    print(
        "\nsummary per class: runs | mass ±2 % reached (median / worst s after moving) | published mass error max | "
        "published gradient max / rms | worst published before convergence"
    )
    for cls, rows in summaries:
        t2 = [r["t2"] for r in rows if r["t2"] is not None]
        gm = [r["gmax"] for r in rows if r["gmax"] is not None]
        gr = [r["grms"] for r in rows if r["grms"] is not None]
        mp = [r["mpub"] for r in rows if r["mpub"] is not None]
        pre = [r["pre"] for r in rows if r["pre"] is not None]
        rl = [r["relearn"] for r in rows if r["relearn"] is not None]
        ma = [r["m_aft"] for r in rows if r["m_aft"] is not None]
        print(
            f"  {cls}: {len(rows)} runs | {len(t2)}/{len(rows)} "
            f"({np.median(t2) if t2 else float('nan'):.2f} / {max(t2) if t2 else float('nan'):.2f} s) | "
            f"{max(mp) if mp else float('nan'):.2f} % | {max(gm) if gm else float('nan'):.4f} / "
            f"{max(gr) if gr else float('nan'):.4f} | {max(pre) if pre else float('nan'):.4f}"
            + (f" | relearn {min(rl):.2f}-{max(rl):.2f} s ({len(rl)}/{len(rows)})" if rl or "load" in cls else "")
            + (f" | published after the relaunch max {max(ma):.2f} %" if ma else "")
        )
    # speed: a 60 s run against the same run without the estimators' work being visible (reference:
    # the baseline strategy, same kernel) — the ratio is what carries across machines
    for strategy in ("baseline", "adaptive"):
        simulate("hill-10deg", strategy=strategy)
    t0 = time.perf_counter()
    for _ in range(20):
        simulate("hill-10deg", strategy="baseline")
    t_base = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    for _ in range(20):
        simulate("hill-10deg", strategy="adaptive")
    t_adp = (time.perf_counter() - t0) / 20
    print(
        f"\nwarm 60 s / 6,000-step run: baseline {t_base * 1000:.1f} ms, adaptive {t_adp * 1000:.1f} ms "
        f"(ratio {t_adp / t_base:.2f}; target ≤ 20 ms)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
