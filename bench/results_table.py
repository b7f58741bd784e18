"""The figures of docs/RESULTS.md that can drift, computed from the simulator.

Each generated block of docs/RESULTS.md sits between ``<!-- results:NAME -->`` and ``<!-- /results:NAME -->``
and is written by this script, never by hand; ``tests/test_docs_figures.py`` renders the same blocks and fails
when the page's numbers differ from the simulator's at the precision printed.

    python bench/results_table.py                     # print every block
    python bench/results_table.py --write             # rewrite the blocks in docs/RESULTS.md
    python bench/results_table.py --check             # exit status 1, with a diff, when the page is stale
    python bench/results_table.py --only paper,energy # some blocks (paper, drivers, energy, estimation)

Blocks: ``paper`` (what the simulator reproduces of the paper: shift times, lowest speed and hunting of
``throttle-ramp`` and ``hill-10deg`` at 22 t, the paper's estimator cases; seed 0, noise on), ``drivers`` (the
speed-following scenarios), ``energy`` (kWh/100 km on the shipped cycles, the descent's recovered energy;
``bench/energy_cycles.py`` prints the same with run times), ``estimation`` (what is known when, per class of
drive, from ``bench/estimator_accuracy.py``'s cases and ``bench/real_drives.py``'s rounds; about 15 s warm).
"""

from __future__ import annotations

import argparse
import difflib
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # the simulator of this checkout, whatever else is installed
    sys.path.insert(0, str(REPO))
RESULTS_MD = REPO / "docs" / "RESULTS.md"
MASS_22T = 22_000.0


def _simulate(*args, **kw):
    from backend.sim import simulate

    return simulate(*args, **kw)


def _moving_index(trace) -> int:
    """First step the truck moves (> 0.5 km/h, the metrics' definition of 'after moving')."""
    moving = np.nonzero(trace["speed_kmh"] > 0.5)[0]
    return int(moving[0]) if moving.size else 0


def _shifts_text(shifts: list[dict]) -> str:
    parts = []
    for s in shifts:
        text = f"{s['from_gear']}→{s['to_gear']} {s['t_s']:.1f} s"
        if s["to_gear"] < s["from_gear"]:
            text += f" at {s['speed_kmh']:.1f} km/h"
        parts.append(text)
    return ", ".join(parts)


def _hunting_text(n: int) -> str:
    return "no hunting" if n == 0 else f"{n} hunting"


# ---------------------------------------------------------------------------------------------------------- paper


def paper_block() -> str:
    """Shift times of the paper's scenarios at 22 t (seed 0, noise on, ``paper-default``) and the estimator cases."""
    rows = ["| scenario (22 t, seed 0, noise on) | ShiftCal | paper |", "| --- | --- | --- |"]
    r = _simulate("throttle-ramp", strategy="baseline", mass_kg=MASS_22T, seed=0)
    rows.append(f"| `throttle-ramp` (Fig. 2), baseline | {_shifts_text(r.summary['shifts'])} | ≈ 30, 52, 92, 100 s |")
    r = _simulate("hill-10deg", strategy="baseline", mass_kg=MASS_22T, seed=0)
    m = r.metrics
    rows.append(
        f"| `hill-10deg`, baseline (exp. 1) | {_shifts_text(r.summary['shifts'])}; "
        f"lowest {m['min_speed_kmh']:.1f} km/h, {_hunting_text(m['hunting_count'])} "
        "| 1→2 ≈ 11 s, 2→1 ≈ 26 s near 5 km/h, 1→2 again |"
    )
    r = _simulate("hill-10deg", strategy="adaptive", mass_kg=MASS_22T, seed=0)
    m = r.metrics
    rows.append(
        f"| `hill-10deg`, adaptive (exp. 2) | {_shifts_text(r.summary['shifts'])}; "
        f"lowest {m['min_speed_kmh']:.1f} km/h, {_hunting_text(m['hunting_count'])}; "
        f"mass published from {m['mass_valid_from_s']:.1f} s | stays in 1st, 1→2 ≈ 38 s |"
    )
    t2, pub, fin, gmax, grms = [], [], [], [], []
    for scenario, mass in (("estimator-hill", 6_800.0), ("estimator-hill", 14_400.0), ("estimator-flat", 22_000.0)):
        for seed in range(3):
            r = _simulate(scenario, mass_kg=mass, seed=seed)
            m, tr = r.metrics, r.trace
            t2.append(m["mass_time_to_2pct_after_moving_s"])
            pub.append(m["mass_valid_from_s"] - float(tr["t_s"][_moving_index(tr)]))
            fin.append(abs(m["mass_error_final_pct"]))
            gmax.append(m["grade_error_published_max_sin"])
            grms.append(m["grade_error_published_rms_sin"])
    rows.append(
        "| `estimator-hill` 6.8 / 14.4 t, `estimator-flat` 22 t (Figs. 5–8; seeds 0–2, baseline) "
        f"| mass within ±2 % for good {min(t2):.1f}–{max(t2):.1f} s after moving (first published "
        f"{min(pub):.1f}–{max(pub):.1f} s after moving), final error ≤ {max(fin):.2f} %; published gradient within "
        f"{max(gmax):.4f} sin α "
        f"(RMS ≤ {max(grms):.4f}) | mass ≈ 1 s, ≤ 4.5 %; gradient ± 0.015 |"
    )
    return "\n".join(rows)


# -------------------------------------------------------------------------------------------------------- drivers


def drivers_block() -> str:
    """The speed-following scenarios, both strategies (seed 0, noise on, their default masses); the descent's
    energy is in the ``energy`` block."""
    rows = ["| scenario | figure | baseline | adaptive |", "| --- | --- | --- | --- |"]
    runs = {s: _simulate("stop-and-go", strategy=s) for s in ("baseline", "adaptive")}
    mass = runs["baseline"].summary["mass_kg"] / 1000
    rows.append(
        f"| `stop-and-go` ({mass:.1f} t, flat) | target speed tracked: error RMS / max, km/h | "
        + " | ".join(
            f"{runs[s].metrics['speed_error_rms_kmh']:.2f} / {runs[s].metrics['speed_error_max_kmh']:.2f}" for s in runs
        )
        + " |"
    )
    runs = {s: _simulate("hill-40kmh", strategy=s) for s in ("baseline", "adaptive")}
    mass = runs["baseline"].summary["mass_kg"] / 1000
    rows.append(
        f"| `hill-40kmh` ({mass:.1f} t, 40 km/h up 6°) | lowest speed, km/h | "
        + " | ".join(f"{runs[s].metrics['min_speed_kmh']:.1f}" for s in runs)
        + " |"
    )
    return "\n".join(rows)


# --------------------------------------------------------------------------------------------------------- energy

CYCLES = ("vecto-urban-delivery", "vecto-regional-delivery")
CYCLE_MASSES_KG = (6_800.0, 14_400.0, 22_000.0)


def energy_block() -> str:
    """kWh/100 km per cycle, mass and strategy (seed 0), the descent's energy (what bench/energy_cycles.py prints),
    and the overspeed protection on a steep descent (the case of tests/sim/test_energy.py)."""
    rows = [
        "| cycle | mass | kWh/100 km baseline / adaptive | kWh/t·km baseline / adaptive "
        "| recovered, % of the energy discharged, baseline / adaptive | shifts baseline / adaptive |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for cycle in CYCLES:
        for mass in CYCLE_MASSES_KG:
            m = {s: _simulate(cycle, strategy=s, mass_kg=mass).metrics for s in ("baseline", "adaptive")}
            b, a = m["baseline"], m["adaptive"]
            rows.append(
                f"| `{cycle}` | {mass / 1000:.1f} t | {b['kwh_per_100km']:.1f} / {a['kwh_per_100km']:.1f} "
                f"| {b['kwh_per_tkm']:.4f} / {a['kwh_per_tkm']:.4f} "
                f"| {100 * b['regen_share']:.1f} / {100 * a['regen_share']:.1f} "
                f"| {b['shift_count']} / {a['shift_count']} |"
            )
    lines = ["\n".join(rows), ""]
    for strategy in ("baseline", "adaptive"):
        r = _simulate("downhill-40kmh", strategy=strategy)
        e = r.energy_j
        released, recovered = -e["potential_j"], -e["battery_charge_j"]
        lines.append(
            f"- `downhill-40kmh`, {r.summary['mass_kg'] / 1000:.0f} t, {strategy}: potential energy released "
            f"{released / 3.6e6:.2f} kWh, recovered into the cells {recovered / 3.6e6:.2f} kWh "
            f"({100 * recovered / released:.1f} %), friction brake {e['brake_j'] / 3.6e3:.2f} Wh."
        )
    lines.append(_overspeed_line())
    return "\n".join(lines)


def _overspeed_line() -> str:
    """22 t on −8° with the pedal released after 10 s: the TCU's overspeed protection, and the same drive without."""
    from backend.sim.scenario import Scenario
    from backend.tcu.defaults import paper_default_dataset
    from backend.truck.motor import PAPER_MOTOR

    descent = Scenario.custom(
        duration_s=120.0,
        mass_kg=22_000.0,
        grade_t_s=[0.0],
        grade_sin=[-0.139],
        pedal_t_s=[0.0, 1.0, 10.0, 10.5],
        pedal_pct=[0.0, 30.0, 30.0, 0.0],
    )
    off = paper_default_dataset().model_copy(deep=True)
    for name in ("OVS_Upshift_rpm", "OVS_Hold_rpm", "OVS_DownshiftMax_rpm"):
        off.parameters[name].values = 30_000.0
    text = []
    for r in (_simulate(descent), _simulate(descent, calibration=off)):
        tr = r.trace
        text.append(
            f"{tr['motor_speed_rpm'].max():,.0f} rpm at most, {tr['speed_kmh'].max():.0f} km/h, "
            f"{r.metrics['overspeed_s']:.0f} s above {PAPER_MOTOR.max_speed_rpm:,.0f} rpm"
        )
    return (
        "- Overspeed protection (`OVS_*`): 22 t on −8°, pedal 30 % for 10 s and then released, baseline: "
        f"{text[0]}; with the protection switched off (`OVS_Upshift_rpm`, `OVS_Hold_rpm`, `OVS_DownshiftMax_rpm` "
        f"at 30,000 rpm): {text[1]}."
    )


# ----------------------------------------------------------------------------------------------------- estimation

#: classes of bench/estimator_accuracy.py shown in the table, with their label on the page
ESTIMATION_CLASSES = {
    "paper estimator cases (Figs. 6-8)": "paper estimator cases (`estimator-hill` 6.8 / 14.4 t, `estimator-flat` 22 t)",
    "hill-10deg, gentle pedal (Fig. 14)": "`hill-10deg`, gentle pedal, 6.8 / 14.4 / 22 t",
    "gentle pedal launch, flat": "gentle pedal launch on the flat, 8–19 t",
    "pedal changes while cruising": "pedal changes while cruising, 8–22 t",
    "braking on -3 deg with brake dabs": "braking on −3° with brake dabs (brake-pressure signal, its gain 5 % off)",
    "driver launch: stop-and-go": "speed-following driver's launches, `stop-and-go`, 6.8–22 t",
    "driver launch: hill held at 40 km/h": "speed-following driver's launches, `hill-40kmh`, 6.8–22 t",
    "load change at a stop (delivery 22->8 t, pick-up 8->22 t)": "load change at a stop (`delivery-stop` 22 → 8 t, "
    "`pickup-stop` 8 → 22 t)",
    "load change at a stop on a 5 % grade and after braking onto a 3 % ramp": "load change at a stop on a 5 % grade, "
    "or after braking onto a 3 % ramp (22 ↔ 8 t)",
    "torque delay 30 ms (calibrated 20 ms), paper cases": "torque delay 30 ms (calibrated 20 ms), paper cases",
    "noise x2, paper cases": "sensor noise × 2, paper cases",
    "model mismatch (f x1.2, eta -0.02), paper cases": "model mismatch (rolling resistance × 1.2, driveline "
    "efficiency − 2 points), paper cases",
}
ESTIMATION_SEEDS = 3


def _f(x: float | None, fmt: str) -> str:
    return "–" if x is None or not np.isfinite(x) else format(x, fmt)


def estimation_block() -> str:
    """Per class of drive: when the mass is known, how far off what is published is (bench/estimator_accuracy.py)."""
    try:  # run as a script (bench/ first on the path) or imported as bench.results_table
        import estimator_accuracy as acc
        import real_drives
    except ImportError:
        from bench import estimator_accuracy as acc
        from bench import real_drives

    rows = [
        "| class of drive | runs | mass within ±2 % for good, s after moving: median / worst (runs) "
        "| published mass error, max | published gradient error max / RMS, sin α "
        "| load change: re-learnt after the relaunch, s / published error after it, max |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for cls, label in ESTIMATION_CLASSES.items():
        runs = [acc.run_case(s, m, kw, seed) for s, m, kw in acc.CLASSES[cls] for seed in range(ESTIMATION_SEEDS)]
        t2 = [r["t2"] for r in runs if r["t2"] is not None]
        mp = [r["mpub"] for r in runs if r["mpub"] is not None]
        gm = [r["gmax"] for r in runs if r["gmax"] is not None]
        gr = [r["grms"] for r in runs if r["grms"] is not None]
        rl = [r["relearn"] for r in runs if r["relearn"] is not None]
        ma = [r["m_aft"] for r in runs if r["m_aft"] is not None]
        known = f"{np.median(t2):.1f} / {max(t2):.1f} ({len(t2)} of {len(runs)})" if t2 else f"– (0 of {len(runs)})"
        change = f"{min(rl):.1f}–{max(rl):.1f} / {max(ma):.1f} %" if rl and ma else "–"
        rows.append(
            f"| {label} | {len(runs)} | {known} | {_f(max(mp) if mp else None, '.1f')} % "
            f"| {_f(max(gm) if gm else None, '.4f')} / {_f(max(gr) if gr else None, '.4f')} | {change} |"
        )
    drives = real_drives.run(seeds=2, out=lambda *_: None)
    rl = [x for r in drives for x in r["relearn"]]
    rows.append(
        f"| whole delivery and collection rounds (`bench/real_drives.py`: VECTO urban and regional, flat and on a "
        f"rolling road ± 7 %, 1.5 t dropped or picked up at every stop ≥ {real_drives.STOP_MIN_S:.0f} s) "
        f"| {len(drives)} rounds, {sum(r['n_changes'] for r in drives)} load changes "
        f"| published {min(r['m_pub'] for r in drives):.0f}–{max(r['m_pub'] for r in drives):.0f} % of the moving "
        f"time; z max {max(r['m_zmax'] for r in drives):.1f} "
        f"| {max(r['m_max'] for r in drives):.1f} % "
        f"| {max(r['g_max'] for r in drives):.4f} / {max(r['g_rms'] for r in drives):.4f}; beyond 3σ in at most "
        f"{max(r['g_z3'] for r in drives):.2f} % of samples "
        f"| re-learnt a median {np.median(rl):.1f} s after moving off, 90 % within {np.percentile(rl, 90):.1f} s; "
        f"{sum(r['missed'] for r in drives)} only after the next stop |"
    )
    return "\n".join(rows)


BLOCKS: dict[str, Callable[[], str]] = {
    "paper": paper_block,
    "drivers": drivers_block,
    "energy": energy_block,
    "estimation": estimation_block,
}


# ------------------------------------------------------------------------------------------------------ the page


def markers(name: str) -> tuple[str, str]:
    return f"<!-- results:{name} -->", f"<!-- /results:{name} -->"


def block_in(text: str, name: str) -> str:
    """The text between a block's markers (stripped), or ValueError when the page has no such block."""
    start, end = markers(name)
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"docs/RESULTS.md has no block {start} … {end}")
    return text[i + len(start) : j].strip("\n")


def replace_block(text: str, name: str, body: str) -> str:
    start, end = markers(name)
    i, j = text.find(start), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"docs/RESULTS.md has no block {start} … {end}")
    return text[: i + len(start)] + "\n" + body + "\n" + text[j:]


def diff(name: str, on_page: str, computed: str) -> str:
    return "\n".join(
        difflib.unified_diff(
            on_page.splitlines(), computed.splitlines(), f"docs/RESULTS.md ({name})", "simulator", lineterm=""
        )
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="rewrite the blocks in docs/RESULTS.md")
    ap.add_argument("--check", action="store_true", help="exit status 1 when docs/RESULTS.md differs")
    ap.add_argument("--only", default="", help="comma-separated block names: " + ", ".join(BLOCKS))
    ap.add_argument("--smoke", action="store_true", help="CI's smoke size: print and check the paper block only")
    args = ap.parse_args(argv)
    if args.smoke:
        args.only, args.check = "paper", True
        print(BLOCKS["paper"]())
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(BLOCKS)
    unknown = [n for n in names if n not in BLOCKS]
    if unknown:
        ap.error(f"unknown block(s) {', '.join(unknown)}; known: {', '.join(BLOCKS)}")
    text = RESULTS_MD.read_text(encoding="utf-8") if args.write or args.check else ""
    stale = 0
    for name in names:
        body = BLOCKS[name]()
        if args.write:
            text = replace_block(text, name, body)
        elif args.check:
            on_page = block_in(text, name)
            if on_page != body:
                stale += 1
                print(diff(name, on_page, body))
        else:
            start, end = markers(name)
            print(f"{start}\n{body}\n{end}\n")
    if args.write:
        RESULTS_MD.write_text(text, encoding="utf-8")
        print(f"rewrote {', '.join(names)} in {RESULTS_MD.relative_to(REPO)}")
    if args.check:
        print(f"{stale} of {len(names)} block(s) stale" if stale else f"{len(names)} block(s) up to date")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
