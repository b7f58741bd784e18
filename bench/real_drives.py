"""The estimators over whole delivery rounds (issue 10, "the drives trucks really do").

A delivery truck's day is not a launch: it is an hour of city or regional driving through traffic,
with the load dropped (or collected) at every stop and the road rising and falling under it. This
bench drives the speed-following driver through the two VECTO mission profiles the simulator ships
(``vecto-urban-delivery``, 3,412 s, and ``vecto-regional-delivery``, 1,675 s; see
``backend/sim/cycles.py``), and

- changes the load in the middle of every stop of at least ``STOP_MIN_S`` but the first (a delivery
  round drops ``DROP_KG`` per stop from a loaded truck, down to the empty truck; a collection round
  picks up as much per stop from an empty one); the TCU is not told;
- runs each on the flat and on a rolling road over distance (``rolling_road``: three sine components
  of 3,000 / 900 / 300 m wavelength and 3 / 2 / 1 % amplitude, clipped to ±7 %, its phases from the
  seed). The shipped cycles carry no gradient; this road is synthetic and says so.

Per run it prints what an engineer reading the trace would judge it by:

``m_pub%``    share of the moving time with the mass published
``m_p95 / m_max``  published mass error, 95th percentile and largest (%)
``m_z3%``     share of the published samples more than 3σ (``mass_est_std_kg``) off; ``m_zmax``
``g_pub%``    share of the moving time with the gradient published
``g_rms / g_max``  published gradient error (sin α)
``g_15%``     share of published gradient samples more than 0.015 off
``g_z3%``     share of them more than 3σ (``grade_sin_est_std``) off (a Gaussian: 0.27 %)
``relearn``   after each load change: time from moving off until the mass is published within ±2 %
              (median / worst / changes never re-learnt before the next one)
``cpu_ms``    the run's CPU time, and its ratio to the plain cycle (flat, no load change, baseline
              strategy; the best of three), measured in the same run

    python bench/real_drives.py [--seeds N] [--quick] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): ``--seeds 1 --quick``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from backend.sim import simulate
from backend.sim.road import DistanceProfile
from backend.sim.scenarios import Scenario, get_scenario

STOP_MIN_S = 15.0  # a stop long enough to hand over a load
DROP_KG = 1500.0
EMPTY_KG = 7500.0
FULL_KG = 22000.0
CYCLES = ("vecto-urban-delivery", "vecto-regional-delivery")


def rolling_road(seed: int, length_m: float = 40_000.0, step_m: float = 25.0) -> DistanceProfile:
    """A synthetic rolling road over distance: sin α as three sine components (3,000 / 900 / 300 m,
    3 / 2 / 1 %), phases from ``seed``, clipped to ±0.07."""
    rng = np.random.default_rng(1000 + seed)
    x_m = np.arange(0.0, length_m + step_m, step_m)
    g = np.zeros_like(x_m)
    for wavelength_m, amp_sin in ((3000.0, 0.03), (900.0, 0.02), (300.0, 0.01)):
        g += amp_sin * np.sin(2.0 * np.pi * x_m / wavelength_m + rng.uniform(0.0, 2.0 * np.pi))
    return DistanceProfile(tuple(x_m), tuple(np.clip(g, -0.07, 0.07)))


def stops_of(scn: Scenario, min_s: float = STOP_MIN_S) -> list[tuple[float, float]]:
    """The cycle's stops (target speed 0) of at least ``min_s``, as (start, end) in s."""
    t = np.arange(0.0, scn.duration_s, 0.1)
    v = np.interp(t, scn.target_speed.t_s, scn.target_speed.values)
    stopped = v < 0.01
    out = []
    k = 0
    while k < len(t):
        if stopped[k]:
            j = k
            while j < len(t) and stopped[j]:
                j += 1
            if t[j - 1] - t[k] >= min_s:
                out.append((float(t[k]), float(t[j - 1])))
            k = j
        else:
            k += 1
    return out


def round_of(cycle: str, kind: str, hilly: bool, seed: int) -> tuple[Scenario, list[tuple[float, float]]]:
    """A delivery (``kind="drop"``, from ``FULL_KG``) or collection (``"pick"``, from ``EMPTY_KG``) round
    on ``cycle``: the scenario and its load changes."""
    base = get_scenario(cycle)
    m0 = FULL_KG if kind == "drop" else EMPTY_KG
    changes = []
    m = m0
    for a, b in stops_of(base)[1:]:
        m = max(m - DROP_KG, EMPTY_KG) if kind == "drop" else min(m + DROP_KG, FULL_KG)
        if changes and m == changes[-1][1]:
            break
        changes.append(((a + b) / 2.0, m))
    scn = dataclasses.replace(
        base.with_load_changes(changes), mass_kg=m0, id=f"{cycle[6:]}-{kind}-{'hilly' if hilly else 'flat'}"
    )
    if hilly:
        road = rolling_road(seed)
        scn = scn.with_grade_over_distance(road.x_m, road.values)
    return scn, changes


def grade_beyond(tr: dict, z: float = 3.0) -> tuple[int, int]:
    """(published gradient samples more than ``z`` of their stated σ (``grade_sin_est_std``) off, samples
    published): whether the band the dashboard draws covers the error."""
    v = (tr["grade_sin_est_valid"] > 0) & np.isfinite(tr["grade_sin_est_std"]) & (tr["grade_sin_est_std"] > 0)
    e = np.abs(tr["grade_sin_est"][v] - tr["grade_sin"][v])
    return int(np.sum(e > z * tr["grade_sin_est_std"][v])), int(np.sum(v))


def drive_metrics(tr: dict, changes: list[tuple[float, float]]) -> dict:
    """The per-run figures of the module docstring, from a trace."""
    moving = np.abs(tr["speed_kmh"]) > 1.0
    mv = tr["mass_est_valid"] > 0
    err_pct = (tr["mass_est_kg"] / tr["mass_kg"] - 1.0) * 100.0
    z = np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / np.where(mv, tr["mass_est_std_kg"], np.inf)
    gv = (tr["grade_sin_est_valid"] > 0) & np.isfinite(tr["grade_sin_est_std"])
    ge = np.abs(tr["grade_sin_est"] - tr["grade_sin"])
    t = tr["t_s"]
    relearn, missed = [], 0
    ends = [c[0] for c in changes[1:]] + [t[-1] + 1.0]
    for (tc, _), t_next in zip(changes, ends, strict=True):
        k0 = int(np.searchsorted(t, tc))
        k_next = int(np.searchsorted(t, t_next))
        go = np.nonzero(moving[k0:k_next])[0]
        if not go.size:
            continue
        km = k0 + int(go[0])
        ok = np.nonzero(mv[km:k_next] & (np.abs(err_pct[km:k_next]) < 2.0))[0]
        if ok.size:
            relearn.append(float(t[km + int(ok[0])] - t[km]))
        else:
            missed += 1
    g_beyond, g_published = grade_beyond(tr)
    return {
        "m_pub": 100.0 * float(np.mean(mv[moving])),
        "m_p95": float(np.percentile(np.abs(err_pct[mv]), 95)) if mv.any() else np.nan,
        "m_max": float(np.max(np.abs(err_pct[mv]))) if mv.any() else np.nan,
        "m_z3": 100.0 * float(np.mean(z[mv] > 3.0)) if mv.any() else np.nan,
        "m_zmax": float(np.max(z[mv])) if mv.any() else np.nan,
        "g_pub": 100.0 * float(np.mean(gv[moving])),
        "g_rms": float(np.sqrt(np.mean(ge[gv] ** 2))) if gv.any() else np.nan,
        "g_max": float(np.max(ge[gv])) if gv.any() else np.nan,
        "g_15": 100.0 * float(np.mean(ge[gv] > 0.015)) if gv.any() else np.nan,
        "g_z3": 100.0 * g_beyond / g_published if g_published else np.nan,
        "relearn": relearn,
        "missed": missed,
    }


def run(seeds: int = 2, quick: bool = False, calibration=None, out=print) -> list[dict]:
    """Run every round and print a row per run and a summary; returns the rows."""
    kw = {} if calibration is None else {"calibration": calibration}
    cycles = CYCLES[1:] if quick else CYCLES
    hdr = (
        f"{'round':28s} {'seed':>4s} {'m_pub%':>6s} {'m_p95':>6s} {'m_max':>6s} {'m_z3%':>6s} {'m_zmax':>6s} "
        f"{'g_pub%':>6s} {'g_rms':>7s} {'g_max':>7s} {'g_15%':>6s} {'g_z3%':>6s} {'relearn s (median/worst/missed)':>32s} "
        f"{'cpu_ms':>7s} {'ratio':>5s}"
    )
    out(f"\n## real drives: delivery and collection rounds (load changed at every stop >= {STOP_MIN_S:.0f} s)\n{hdr}")
    rows = []
    for cycle in cycles:
        ref = get_scenario(cycle)
        simulate(ref, strategy="baseline")  # warm
        ref_ms = np.inf
        for _ in range(3):
            c0 = time.process_time()
            simulate(ref, strategy="baseline", seed=0)
            ref_ms = min(ref_ms, (time.process_time() - c0) * 1000.0)
        for kind in ("drop", "pick"):
            for hilly in (False, True):
                for seed in range(seeds):
                    scn, changes = round_of(cycle, kind, hilly, seed)
                    c0 = time.process_time()
                    tr = simulate(scn, seed=seed, **kw).trace
                    cpu_ms = (time.process_time() - c0) * 1000.0
                    r = drive_metrics(tr, changes)
                    r.update(label=scn.id, seed=seed, cpu_ms=cpu_ms, ratio=cpu_ms / ref_ms, n_changes=len(changes))
                    rows.append(r)
                    rl = r["relearn"]
                    rl_s = f"{np.median(rl):.1f} / {max(rl):.1f} / {r['missed']}" if rl else f"- / - / {r['missed']}"
                    out(
                        f"{r['label']:28s} {seed:4d} {r['m_pub']:6.1f} {r['m_p95']:6.2f} {r['m_max']:6.2f} "
                        f"{r['m_z3']:6.2f} {r['m_zmax']:6.1f} {r['g_pub']:6.1f} {r['g_rms']:7.4f} {r['g_max']:7.4f} "
                        f"{r['g_15']:6.2f} {r['g_z3']:6.2f} {rl_s:>32s} {cpu_ms:7.0f} {r['ratio']:5.2f}"
                    )
    rl = [x for r in rows for x in r["relearn"]]
    out(
        f"  real drives: {len(rows)} rounds, {sum(r['n_changes'] for r in rows)} load changes | mass published "
        f"{min(r['m_pub'] for r in rows):.1f}-{max(r['m_pub'] for r in rows):.1f} % of the moving time, error p95 max "
        f"{max(r['m_p95'] for r in rows):.2f} %, max {max(r['m_max'] for r in rows):.2f} %, beyond 3σ max "
        f"{max(r['m_z3'] for r in rows):.2f} % of samples (z max {max(r['m_zmax'] for r in rows):.1f}) | gradient "
        f"published {min(r['g_pub'] for r in rows):.1f}-{max(r['g_pub'] for r in rows):.1f} %, RMS max "
        f"{max(r['g_rms'] for r in rows):.4f}, max {max(r['g_max'] for r in rows):.4f}, > 0.015 in "
        f"{max(r['g_15'] for r in rows):.2f} %, beyond 3σ in max {max(r['g_z3'] for r in rows):.2f} % | relearn "
        f"median {np.median(rl):.1f} s, 90th percentile {np.percentile(rl, 90):.1f} s, worst {max(rl):.1f} s, "
        f"never {sum(r['missed'] for r in rows)} | CPU ratio to the plain cycle median "
        f"{np.median([r['ratio'] for r in rows]):.2f} ({min(r['ratio'] for r in rows):.2f}-{max(r['ratio'] for r in rows):.2f})"
    )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="the regional cycle only")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: one seed, the regional cycle")
    args = ap.parse_args()
    if args.smoke:
        args.seeds, args.quick = 1, True
    run(args.seeds, args.quick)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
