"""Robustness sweep: a scenario over a grid of masses × hill peak gradients × strategies.

The map an engineer looks at before trusting a calibration: for every cell the shift count, the
hunting count (a shift undoing the previous one within 20 s), the minimum speed on the hill, the
time to climb and the energy.  The cells run in parallel in a process pool (``spawn`` workers; the
numba cache on disk makes a worker's start cheap once the kernel has been compiled once: about
2–3 s for a pool of 2, against about 7 ms per run, so grids below ``POOL_MIN_CELLS`` runs stay in
this process unless ``workers`` is given).

>>> from backend.sim.sweep import sweep
>>> res = sweep([6800, 22000], [0, 5, 10])          # doctest: +SKIP
>>> print(res.format_table())                        # doctest: +SKIP

Metrics of a cell (``SweepCell.metrics``):

``shift_count``, ``hunting_count``, ``energy_kwh``, ``kwh_per_100km``
    As in the single-run summary (``energy_kwh``: motor traction minus regeneration, kWh;
    ``kwh_per_100km``: energy taken from the battery per 100 km).
``min_hill_speed_kmh``
    Lowest vehicle speed while the gradient is at least half of the hill's peak (the steep part of
    the hill, whatever the peak); ``None`` on a flat road.
``time_to_climb_s``
    The built-in hills are defined over time, so the time spent on them is fixed; what differs
    between strategies is how far the truck gets.  The time to climb is the time from the start of
    the hill (first sin α > 0) to cover the distance that every strategy of the same cell covered
    while on the hill (the shortest of their hill distances): the same stretch of road, climbed by
    each strategy.  With a single strategy it is the hill's duration.  ``None`` on a flat road.
``hill_distance_m``
    Distance covered while the gradient is positive.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.sim.hill_scaling import MAX_PEAK_GRADE_DEG, scaled_scenario
from backend.sim.scenarios import Scenario, get_scenario
from backend.sim.simulation import STRATEGIES, as_strategy, resolve_calibration, simulate

DEFAULT_MASSES_KG = (6800.0, 9333.0, 11866.0, 14400.0, 16933.0, 19466.0, 22000.0)
DEFAULT_PEAK_GRADES_DEG = tuple(float(d) for d in range(0, 11))
MAX_CELLS = 20_000
POOL_MIN_CELLS = 400
"""With ``workers=None`` smaller grids run in this process: a run takes about 7 ms once warm, while
starting a pool of spawn workers (interpreter, imports, numba cache) costs about 2–3 s."""


@dataclass(frozen=True)
class SweepCell:
    """One run of the sweep: strategy, mass (kg), peak gradient (degrees), its metrics and shifts."""

    strategy: str
    mass_kg: float
    peak_grade_deg: float
    metrics: dict[str, Any]
    shifts: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "strategy": self.strategy,
            "mass_kg": self.mass_kg,
            "peak_grade_deg": self.peak_grade_deg,
            "metrics": dict(self.metrics),
            "shifts": list(self.shifts),
        }


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` returns.

    Attributes
    ----------
    scenario : str
        Scenario id.
    masses_kg, peak_grades_deg : tuple of float
        The grid axes.
    strategies : tuple of str
    seed : int
    noise : bool
    cells : list[SweepCell]
        One per strategy × mass × peak gradient (that order).
    workers : int
        Worker processes used (0: ran in this process).
    wall_s : float
        Wall time of the sweep, s.
    """

    scenario: str
    masses_kg: tuple[float, ...]
    peak_grades_deg: tuple[float, ...]
    strategies: tuple[str, ...]
    seed: int
    noise: bool
    cells: list[SweepCell]
    workers: int
    wall_s: float

    def cell(self, strategy: str, mass_kg: float, peak_grade_deg: float) -> SweepCell:
        """The cell of ``strategy`` at ``mass_kg`` and ``peak_grade_deg``; ``KeyError`` if not in the grid."""
        for c in self.cells:
            if c.strategy == strategy and c.mass_kg == float(mass_kg) and c.peak_grade_deg == float(peak_grade_deg):
                return c
        raise KeyError(f"no cell {strategy} / {mass_kg} kg / {peak_grade_deg}°")

    def grid(self, metric: str, strategy: str) -> np.ndarray:
        """``metric`` of ``strategy`` as an array ``[mass, peak grade]`` (NaN where ``None``)."""
        out = np.full((len(self.masses_kg), len(self.peak_grades_deg)), np.nan)
        for c in self.cells:
            if c.strategy == strategy:
                v = c.metrics.get(metric)
                out[self.masses_kg.index(c.mass_kg), self.peak_grades_deg.index(c.peak_grade_deg)] = (
                    np.nan if v is None else float(v)
                )
        return out

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict of the sweep."""
        return {
            "scenario": self.scenario,
            "masses_kg": list(self.masses_kg),
            "peak_grades_deg": list(self.peak_grades_deg),
            "strategies": list(self.strategies),
            "seed": self.seed,
            "noise": self.noise,
            "workers": self.workers,
            "wall_s": round(self.wall_s, 3),
            "cells": [c.as_dict() for c in self.cells],
        }

    def format_table(self) -> str:
        """The table an engineer reads: one row per mass × peak gradient, a column group per strategy."""
        cols = (
            ("shifts", "shift_count", "{:>6d}", 6),
            ("hunt", "hunting_count", "{:>4d}", 4),
            ("vmin", "min_hill_speed_kmh", "{:>6.2f}", 6),
            ("t_climb", "time_to_climb_s", "{:>7.2f}", 7),
            ("kWh", "energy_kwh", "{:>6.3f}", 6),
        )
        by_key = {(c.strategy, c.mass_kg, c.peak_grade_deg): c for c in self.cells}
        head1 = f"{'':>8} {'':>5} "
        head2 = f"{'mass_kg':>8} {'peak°':>5} "
        for s in self.strategies:
            width = sum(w + 1 for *_, w in cols) - 1
            head1 += f"| {s:^{width}} "
            head2 += "| " + " ".join(f"{name:>{w}}" for name, _, _, w in cols) + " "
        lines = [
            f"sweep {self.scenario}: {len(self.masses_kg)} masses × {len(self.peak_grades_deg)} peak "
            f"gradients × {len(self.strategies)} strategies = {len(self.cells)} runs, seed {self.seed}, "
            f"noise {'on' if self.noise else 'off'}, {self.workers or 'no'} worker processes, "
            f"{self.wall_s:.2f} s",
            "vmin: lowest speed where sin α ≥ half the peak (km/h); t_climb: time to cover the hill "
            "distance every strategy reached (s); kWh: net motor energy",
            head1.rstrip(),
            head2.rstrip(),
        ]
        for m in self.masses_kg:
            for g in self.peak_grades_deg:
                row = f"{m:>8.0f} {g:>5.1f} "
                for s in self.strategies:
                    c = by_key[(s, m, g)]
                    parts = []
                    for _, key, fmt, w in cols:
                        v = c.metrics.get(key)
                        parts.append(f"{'-':>{w}}" if v is None else fmt.format(v))
                    row += "| " + " ".join(parts) + " "
                lines.append(row.rstrip())
        for s in self.strategies:
            hunt = self.grid("hunting_count", s)
            n_bad = int(np.sum(hunt > 0))
            lines.append(
                f"{s}: hunting in {n_bad} of {hunt.size} cells (total {int(np.nansum(hunt))}), "
                f"shifts {int(np.nansum(self.grid('shift_count', s)))}"
            )
        return "\n".join(lines)


# ---------------------------------------------------------------- the cell runner (CLI and API)
_WORKER_CAL = None


def _init_worker(cal) -> None:
    global _WORKER_CAL
    _WORKER_CAL = cal


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers and NaN as ``None`` (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and obj != obj:  # NaN
        return None
    return obj


def run_cells(
    scenario: Scenario, cells: list[tuple[str, float, float]], seed: int, noise: bool, cal=None
) -> list[dict[str, Any]]:
    """Simulate ``cells`` (strategy, mass_kg, peak_grade_deg) on ``scenario`` scaled to each peak.

    The one cell runner of the sweeps (``sweep`` here and the API's ``backend.services.sweeps``).

    Parameters
    ----------
    scenario : Scenario
    cells : list of (str, float, float)
        Strategy, mass (kg), peak gradient (degrees).
    seed : int
        Sensor-noise seed of every run.
    noise : bool
    cal : TcuCalibration, optional
        Default: the one this worker process was started with (``_init_worker``), else paper-default.

    Returns
    -------
    list of dict
        ``{strategy, mass_kg, peak_grade_deg, metrics, shifts, hill_curve}`` per cell.  ``metrics`` are the
        run's summary metrics (strict JSON) plus ``min_hill_speed_kmh`` and ``hill_distance_m`` (``None`` on a
        flat road) and ``time_to_climb_s`` (``None`` until :func:`fill_time_to_climb` sees the whole grid);
        ``hill_curve`` (time and distance since the hill started, every 50 ms) feeds that function.
    """
    cal = _WORKER_CAL if cal is None else cal
    out = []
    for strategy, mass_kg, peak_deg in cells:
        scn = scaled_scenario(scenario, peak_deg)
        res = simulate(scn, strategy=as_strategy(strategy), mass_kg=mass_kg, seed=seed, noise=noise, calibration=cal)
        tr = res.trace
        grade = tr["grade_sin"]
        peak = float(np.max(grade)) if grade.size else 0.0
        metrics: dict[str, Any] = jsonable(dict(res.summary.get("metrics", {})))
        metrics.update({"min_hill_speed_kmh": None, "time_to_climb_s": None, "hill_distance_m": None})
        hill_curve = None
        if peak > 0.0:
            steep = grade >= 0.5 * peak
            metrics["min_hill_speed_kmh"] = round(float(tr["speed_kmh"][steep].min()), 3)
            on_hill = np.nonzero(grade > 0.0)[0]
            i0, i1 = int(on_hill[0]), int(on_hill[-1])
            x = tr["distance_m"]
            metrics["hill_distance_m"] = round(float(x[i1] - x[i0]), 2)
            step = max(1, int(round(0.05 / res.summary["dt_s"])))
            hill_curve = (
                (tr["t_s"][i0 : i1 + 1 : step] - tr["t_s"][i0]).tolist(),
                (x[i0 : i1 + 1 : step] - x[i0]).tolist(),
            )
        out.append(
            {
                "strategy": strategy,
                "mass_kg": mass_kg,
                "peak_grade_deg": peak_deg,
                "metrics": metrics,
                "shifts": jsonable(res.summary["shifts"]),
                "hill_curve": hill_curve,
            }
        )
    return out


def fill_time_to_climb(cells: list[dict[str, Any]]) -> None:
    """Fill ``time_to_climb_s`` of the cells sharing a mass and peak grade (see the module doc), in place."""
    groups: dict[tuple[float, float], list[dict[str, Any]]] = {}
    for c in cells:
        if c["hill_curve"] is not None:
            groups.setdefault((c["mass_kg"], c["peak_grade_deg"]), []).append(c)
    for group in groups.values():
        d_common = min(c["hill_curve"][1][-1] for c in group)
        for c in group:
            t, x = (np.asarray(v) for v in c["hill_curve"])
            if d_common <= 0.0 or x.size < 2:
                continue
            k = int(np.searchsorted(x, d_common, side="left"))
            k = min(max(k, 1), x.size - 1)
            # x is non-decreasing: interpolate the time at which the common distance is reached
            t_hit = t[k - 1] + (t[k] - t[k - 1]) * (d_common - x[k - 1]) / max(x[k] - x[k - 1], 1e-12)
            c["metrics"]["time_to_climb_s"] = round(float(t_hit), 3)


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def sweep(
    masses_kg,
    peak_grades_deg,
    strategies=("baseline", "adaptive"),
    scenario: str | Scenario = "hill-10deg",
    calibration=None,
    seed: int = 0,
    noise: bool = True,
    workers: int | None = None,
) -> SweepResult:
    """Run ``scenario`` over masses × peak gradients × strategies in parallel.

    Parameters
    ----------
    masses_kg : sequence of float
        Vehicle masses, kg (each within 1,000–60,000).
    peak_grades_deg : sequence of float
        Peak gradients of the hill, degrees (0–20, ``MAX_PEAK_GRADE_DEG``); the scenario's gradient
        profile is scaled to each
        (``Scenario.with_peak_grade``).
    strategies : sequence of {"baseline", "adaptive"}
    scenario : str or Scenario
        A built-in scenario id or a ``Scenario`` with a hill.
    calibration : Dataset or TcuCalibration, optional
        TCU calibration (default: ``paper-default``); converted once, sent once to each worker.
    seed : int
        Sensor-noise seed of every run.
    noise : bool
        ``False``: ideal sensors.
    workers : int, optional
        Worker processes; 0 or 1 runs in this process.  Default: the cores this process may use, for
        grids of at least ``POOL_MIN_CELLS`` runs (smaller ones run in this process, faster than
        starting a pool).

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        An empty or invalid axis, an unknown strategy, a mass or gradient out of range (named).
    KeyError
        Unknown scenario id.
    """
    scn = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(scn, Scenario):
        raise TypeError("scenario must be a scenario id or a Scenario")
    masses = tuple(float(m) for m in masses_kg)
    grades = tuple(float(g) for g in peak_grades_deg)
    strats = tuple(strategies)
    for name, axis_ in (("masses_kg", masses), ("peak_grades_deg", grades), ("strategies", strats)):
        if not axis_:
            raise ValueError(f"{name}: at least one value is needed")
        if len(set(axis_)) != len(axis_):
            raise ValueError(f"{name}: duplicate values {list(axis_)}")
    for m in masses:
        if not np.isfinite(m) or not (1000.0 <= m <= 60000.0):
            raise ValueError(f"masses_kg: {m} is outside 1000..60000 kg")
    for g in grades:
        try:
            scaled_scenario(scn, g)
        except ValueError as exc:
            raise ValueError(f"peak_grades_deg: {exc}") from None
    for s in strats:
        if s not in STRATEGIES:
            raise ValueError(f"strategies: {s!r} is not one of {', '.join(STRATEGIES)}")
    cells = [(s, m, g) for s in strats for m in masses for g in grades]
    if len(cells) > MAX_CELLS:
        raise ValueError(f"the grid has {len(cells)} runs, at most {MAX_CELLS}")
    cal = resolve_calibration(calibration)
    if workers is None:
        n_workers = _default_workers() if len(cells) >= POOL_MIN_CELLS else 0
    else:
        n_workers = int(workers)
    if n_workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    n_workers = min(n_workers, len(cells))
    t0 = time.perf_counter()
    if n_workers <= 1:
        n_workers = 0
        results = run_cells(scn, cells, seed, noise, cal)
    else:
        # interleave so that every chunk mixes light/heavy and flat/steep runs (similar cost)
        n_chunks = min(len(cells), n_workers * 4)
        chunks = [cells[i::n_chunks] for i in range(n_chunks)]
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=n_workers, mp_context=ctx, initializer=_init_worker, initargs=(cal,)
        ) as pool:
            parts = list(pool.map(run_cells, [scn] * n_chunks, chunks, [seed] * n_chunks, [noise] * n_chunks))
        by_key = {(r["strategy"], r["mass_kg"], r["peak_grade_deg"]): r for part in parts for r in part}
        results = [by_key[c] for c in cells]
    fill_time_to_climb(results)
    wall = time.perf_counter() - t0
    out_cells = [
        SweepCell(r["strategy"], r["mass_kg"], r["peak_grade_deg"], r["metrics"], r["shifts"]) for r in results
    ]
    return SweepResult(
        scenario=scn.id,
        masses_kg=masses,
        peak_grades_deg=grades,
        strategies=strats,
        seed=seed,
        noise=noise,
        cells=out_cells,
        workers=n_workers,
        wall_s=wall,
    )


# ---------------------------------------------------------------- command line
def _floats(text: str) -> list[float]:
    """``"6800,14400,22000"`` or ``"6800:22000:7"`` (start:stop:count, inclusive) → floats."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(f"{text!r}: expected start:stop:count")
        try:
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected start:stop:count") from None
        if count < 1:
            raise argparse.ArgumentTypeError(f"{text!r}: count must be at least 1")
        return [float(v) for v in np.linspace(start, stop, count)]
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None


def build_parser() -> argparse.ArgumentParser:
    """Arguments of ``shiftcal sweep``."""
    p = argparse.ArgumentParser(
        prog="shiftcal sweep", description="Mass × peak-gradient robustness sweep of a hill scenario."
    )
    p.add_argument("--scenario", default="hill-10deg", help="built-in scenario id (default hill-10deg)")
    p.add_argument(
        "--masses-kg",
        type=_floats,
        default=list(DEFAULT_MASSES_KG),
        help="masses: 'a,b,c' or 'start:stop:count' (default 6800:22000:7)",
    )
    p.add_argument(
        "--peak-grades-deg",
        type=_floats,
        default=list(DEFAULT_PEAK_GRADES_DEG),
        help=f"hill peak gradients in degrees, 0..{MAX_PEAK_GRADE_DEG:g} (default 0:10:11)",
    )
    p.add_argument("--strategies", default="baseline,adaptive", help="comma-separated (default baseline,adaptive)")
    p.add_argument("--calibration", metavar="DATASET.json", help="calibration dataset as JSON (default paper-default)")
    p.add_argument("--seed", type=int, default=0, help="sensor-noise seed")
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help=f"worker processes (default: all cores from {POOL_MIN_CELLS} runs on; 0: none)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    return p


def cli_main(argv: list[str]) -> int:
    """``shiftcal sweep``: print the table (or JSON); 0 on success, 2 on bad arguments."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed the message
        return int(exc.code or 0)
    calibration = None
    if args.calibration:
        from calib_store.model import Dataset

        try:
            with open(args.calibration, encoding="utf-8") as fh:
                calibration = Dataset.model_validate_json(fh.read())
        except (OSError, ValueError) as exc:
            print(f"shiftcal sweep: --calibration: {exc}", file=sys.stderr)
            return 2
    try:
        res = sweep(
            args.masses_kg,
            args.peak_grades_deg,
            strategies=tuple(s.strip() for s in args.strategies.split(",") if s.strip()),
            scenario=args.scenario,
            calibration=calibration,
            seed=args.seed,
            noise=not args.no_noise,
            workers=args.workers,
        )
    except (KeyError, ValueError, TypeError) as exc:
        msg = exc.args[0] if exc.args else str(exc)
        print(f"shiftcal sweep: {msg}", file=sys.stderr)
        return 2
    print(json.dumps(res.as_dict()) if args.json else res.format_table())
    return 0


if __name__ == "__main__":
    raise SystemExit(cli_main(sys.argv[1:]))
