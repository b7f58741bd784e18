"""Automatic calibration of the two gradient tables of the paper's method (section 3.2).

The paper fills ``GEST_DaccComp_mps2`` (compensation of Δa over estimated mass) and
``GEST_GradeTable_sin`` (compensated Δa → sin α) by hand, stage by stage. Here the same two stages
run automatically on simulated data:

1. *Sweep.* Simulate the TCU in the loop (sensor noise on) over a grid of masses × constant road
   gradients × pedal levels (pedal steps make ``acc0`` vary within each run). The TCU's own
   signals are recomputed from each trace's measurement records with ``estimate_log`` — the same
   compiled estimator — so the tables are fitted on what the TCU computes: its estimated mass,
   its ``acc0`` and its measured ``acc``.
2. *Stage 1, compensation.* On the flat runs the gradient is zero, so ``Δa`` is all compensation:
   least squares of ``Δa = Σ comp[j, i]·B_ji(m̂, acc0)`` (``B`` the bilinear interpolation weights
   of the map, exactly as the TCU interpolates it). A flat road never reaches the large ``acc0`` of
   a loaded truck climbing in 1st gear, so the hill runs join this stage with the Eq. 1 share of
   their (known, simulated) gradient removed from ``Δa``.
3. *Stage 2, gradient curve.* On every run, ``Δa_c = Δa − comp(m̂, acc0)`` and least squares of
   ``sin α = Σ grade[j]·B_j(Δa_c)``.

Both fits carry a small ridge towards the tables implied by Eq. 1 (``physical_tables``), so cells
the sweep does not reach keep physical values instead of arbitrary ones; the fit report says per
cell how much data it had (coverage: summed interpolation weight and sample count) and its RMS
residual. Only samples the table method itself would use are fitted: moving, no brake, in gear
and settled after a shift, after the mass estimate has converged.

``shiftcal autocal`` runs it from the command line; ``--save NAME`` stores the result as a new
version of calibration ``NAME``. This module only returns the result: the numeric core neither imports
nor writes the calibration store, the saving is ``backend.services.autocal.save_version``, handed to
:func:`cli_main` by the ``shiftcal`` command.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from backend.tcu.estimator_params import table_parameters
from backend.tcu.estimator_replay import estimate_log
from backend.tcu.estimator_tables import physical_tables
from calib_store.model import Dataset, Parameter

G = 9.81


@dataclass(frozen=True)
class SweepSpec:
    """The simulated sweep the tables are fitted on.

    Attributes
    ----------
    masses_kg : tuple of float
        Vehicle masses.
    grades_sin : tuple of float
        Constant road gradients of the hill runs (sin α); the flat runs (0) are always included.
    pedals_pct : tuple of float
        Pedal levels (each run steps the pedal between the level and half of it).
    duration_s : float
        Length of each run, s.
    seed : int
        Sensor-noise seed of the first run (each run gets its own seed from it).
    """

    masses_kg: tuple[float, ...] = (6800.0, 9000.0, 11866.0, 14400.0, 17000.0, 19500.0, 22000.0)
    grades_sin: tuple[float, ...] = (-0.04, 0.04, 0.08, 0.12, 0.16, 0.2)
    pedals_pct: tuple[float, ...] = (40.0, 70.0, 100.0)
    duration_s: float = 30.0
    seed: int = 0

    def validate(self) -> None:
        """Raise ``ValueError`` naming the bad field."""
        if not self.masses_kg or any(not (1000.0 <= m <= 60000.0) for m in self.masses_kg):
            raise ValueError("masses_kg: need at least one mass within 1000..60000 kg")
        if any(abs(g) > 0.3 for g in self.grades_sin):
            raise ValueError("grades_sin: |sin α| must be at most 0.3")
        if not self.pedals_pct or any(not (5.0 <= p <= 100.0) for p in self.pedals_pct):
            raise ValueError("pedals_pct: need at least one pedal level within 5..100 %")
        if not (10.0 <= self.duration_s <= 600.0):
            raise ValueError("duration_s: must be within 10..600 s")


QUICK_SWEEP = SweepSpec(
    masses_kg=(6800.0, 14400.0, 22000.0), grades_sin=(0.06, 0.14), pedals_pct=(60.0, 100.0), duration_s=25.0
)


@dataclass
class AutocalResult:
    """Fitted tables as calibration parameters, and the fit report."""

    parameters: list[Parameter]
    comp_mps2: np.ndarray
    grade_sin: np.ndarray
    report: dict[str, Any] = field(default_factory=dict)

    def changes(self) -> dict[str, dict[str, Any]]:
        """The result as ``calib_store`` changes (``{name: {"values": ...}}``)."""
        return {
            p.name: {"values": p.values, "x": p.x, **({"y": p.y} if p.y is not None else {})} for p in self.parameters
        }

    def apply(self, ds: Dataset) -> Dataset:
        """A copy of ``ds`` with the fitted tables."""
        params = dict(ds.parameters)
        for p in self.parameters:
            params[p.name] = p
        return ds.model_copy(update={"parameters": params})


def _scenario(mass_kg: float, grade_sin: float, pedal_pct: float, duration_s: float):
    from backend.sim.scenarios import Scenario

    p, h = pedal_pct, 0.5 * pedal_pct
    t = duration_s
    return Scenario.custom(
        duration_s=t,
        mass_kg=mass_kg,
        grade_t_s=(0.0,),
        grade_sin=(grade_sin,),
        pedal_t_s=(0.0, 3.0, 0.4 * t, 0.4 * t + 1.0, 0.7 * t, 0.7 * t + 1.0),
        pedal_pct=(0.0, p, p, h, h, p),
        id="autocal",
        title="autocal sweep run",
    )


def _run(mass_kg, grade_sin, pedal_pct, duration_s, seed, calibration):
    from backend.sim import simulate
    from backend.tcu.measurement import measurements_from_trace

    res = simulate(_scenario(mass_kg, grade_sin, pedal_pct, duration_s), seed=seed, calibration=calibration)
    tr = res.trace
    sig = estimate_log(
        measurements_from_trace(tr), calibration.estimator, calibration.vehicle, dt_s=float(tr["t_s"][1] - tr["t_s"][0])
    )
    return tr, sig


def fit_mask(
    trace: dict[str, np.ndarray], sig: dict[str, np.ndarray], settle_s: float = 1.0, dt_s: float = 0.01, step: int = 4
) -> np.ndarray:
    """Samples the table method uses (moving, no brake, settled in gear, mass converged), every ``step``-th."""
    phase = trace["shift_phase"]
    n = phase.size
    since = np.zeros(n)
    acc = 1e9
    for k in range(n):
        acc = 0.0 if phase[k] != 0 else acc + dt_s
        since[k] = acc
    # the tables serve a working mass estimate: fit only samples where the TCU's estimate is within
    # 3 % of the simulated (known) mass — before the estimator has learnt the mass, its initial value
    # would teach the compensation map the wrong column
    true_m = trace["mass_kg"]
    conv = np.abs(sig["mass_est_kg"] - true_m) <= 0.03 * true_m
    m = (sig["moving"] > 0) & (trace["brake_pct"] <= 0) & (since >= settle_s) & conv & (trace["speed_kmh"] > 2.0)
    keep = np.zeros(n, dtype=bool)
    keep[::step] = True
    return m & keep


def _seg(x: np.ndarray, xs: np.ndarray, clamp: bool) -> tuple[np.ndarray, np.ndarray]:
    i = np.clip(np.searchsorted(xs, x) - 1, 0, xs.size - 2)
    t = (x - xs[i]) / (xs[i + 1] - xs[i])
    if clamp:
        t = np.clip(t, 0.0, 1.0)
    return i, t


def map_basis(mass_kg, acc0, mass_axis, acc0_axis) -> np.ndarray:
    """Weights of each map cell (``iy·nx + ix``) in the TCU's interpolation (mass clamped, acc0 linear)."""
    i, tx = _seg(np.asarray(mass_kg, float), mass_axis, True)
    j, ty = _seg(np.asarray(acc0, float), acc0_axis, False)
    nx = mass_axis.size
    B = np.zeros((i.size, nx * acc0_axis.size))
    r = np.arange(i.size)
    for dj, wy in ((0, 1.0 - ty), (1, ty)):
        for di, wx in ((0, 1.0 - tx), (1, tx)):
            np.add.at(B, (r, (j + dj) * nx + i + di), wy * wx)
    return B


def curve_basis(x, axis_) -> np.ndarray:
    """Weights of each curve point in the TCU's interpolation (linear extrapolation at the ends)."""
    i, t = _seg(np.asarray(x, float), axis_, False)
    B = np.zeros((i.size, axis_.size))
    r = np.arange(i.size)
    np.add.at(B, (r, i), 1.0 - t)
    np.add.at(B, (r, i + 1), t)
    return B


def _ridge(B, y, prior, reg):
    n = B.shape[1]
    A = B.T @ B + reg * np.eye(n)
    return np.linalg.solve(A, B.T @ y + reg * prior)


def _cell_report(B, resid):
    w = np.abs(B)
    cover = w.sum(axis=0)
    count = (w > 0.1).sum(axis=0)
    rms = np.sqrt((w * resid[:, None] ** 2).sum(axis=0) / np.maximum(cover, 1e-12))
    rms[cover < 1e-9] = np.nan
    return cover, count, rms


def autocal(
    spec: SweepSpec | None = None,
    *,
    calibration=None,
    reg: float = 200.0,
    stage1_hills: bool = True,
    mass_tol: float = 0.03,
    validate: bool = True,
    progress=None,
) -> AutocalResult:
    """Simulate the sweep and fit both gradient tables by least squares.

    Parameters
    ----------
    spec : SweepSpec, optional
        The sweep (default: ``SweepSpec()``; ``QUICK_SWEEP`` for a fast check).
    calibration : TcuCalibration or Dataset, optional
        The TCU calibration the runs use (default ``paper-default``); its table axes are kept.
    reg : float
        Ridge weight towards the Eq. 1 tables (in units of "samples").
    mass_tol : float
        Runs whose final mass estimate misses the true mass by more than this fraction are left
        out (listed in the report's ``skipped_runs``).
    stage1_hills : bool
        Fit the compensation on the hill runs too (their known gradient's Eq. 1 share removed);
        ``False``: flat runs only, as the paper's first stage.
    validate : bool
        Also simulate ``estimator-hill`` at 12,500 kg (not in the sweep) and report the fitted
        tables' gradient error on it.

    Returns
    -------
    AutocalResult
    """
    from backend.sim.simulation import resolve_calibration

    t0 = time.perf_counter()
    spec = spec or SweepSpec()
    spec.validate()
    cal = resolve_calibration(calibration)
    e = cal.estimator
    mx, ay, gx = e.comp_mass_kg, e.comp_acc0_mps2, e.grade_dacc_mps2
    prior_comp, prior_grade = physical_tables(cal.vehicle.mass_unloaded_kg, cal.vehicle.roll_coeff)
    if prior_comp.shape != (ay.size, mx.size) or prior_grade.shape != gx.shape:
        prior_comp = np.zeros((ay.size, mx.size))
        prior_grade = gx / G
    # per run: the fitted samples' (estimated mass, acc0, Δa, true sin α)
    flat: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    hill: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    skipped: list[dict[str, float]] = []
    seed = spec.seed
    grades = (0.0,) + tuple(g for g in spec.grades_sin if g != 0.0)
    for g in grades:
        for m in spec.masses_kg:
            for p in spec.pedals_pct:
                tr, sig = _run(m, g, p, spec.duration_s, seed, cal)
                seed += 1
                k = fit_mask(tr, sig)
                # the tables are meant for a working mass estimate: runs where the TCU's estimate
                # missed the (simulated, known) mass by more than mass_tol are not fitted on
                if abs(sig["mass_est_kg"][-1] - m) > mass_tol * m:
                    skipped.append(
                        {
                            "mass_kg": m,
                            "grade_sin": g,
                            "pedal_pct": p,
                            "mass_est_kg": round(float(sig["mass_est_kg"][-1]), 1),
                        }
                    )
                    continue
                rec = (sig["mass_est_kg"][k], sig["acc0_mps2"][k], sig["dacc_mps2"][k], tr["grade_sin"][k])
                (flat if g == 0.0 else hill).append(rec)
                if progress:
                    progress(f"m={m:.0f} kg sin α={g:+.3f} pedal={p:.0f} %: {int(k.sum())} samples")
    # stage 1: compensation map — on the flat runs Δa is all compensation; the hill runs add the
    # high-acc0 cells a flat road never reaches, with the gradient's own Eq. 1 share removed
    # (the simulated truth is known): target Δa − g·(sin α + f·(cos α − 1))
    runs1 = flat + (hill if stage1_hills else [])
    m_f, a0_f, da_f, s_f = (np.concatenate(c) for c in zip(*runs1, strict=True))
    f = cal.vehicle.roll_coeff
    da_f = da_f - G * (s_f + f * (np.sqrt(1.0 - s_f * s_f) - 1.0))
    B1 = map_basis(m_f, a0_f, mx, ay)
    comp = _ridge(B1, da_f, prior_comp.ravel(), reg).reshape(ay.size, mx.size)
    res1 = da_f - B1 @ comp.ravel()
    # stage 2: gradient curve on all runs
    allr = [np.concatenate(c) for c in zip(*(flat + hill), strict=True)]
    m_a, a0_a, da_a, s_a = allr
    dac = da_a - map_basis(m_a, a0_a, mx, ay) @ comp.ravel()
    B2 = curve_basis(dac, gx)
    grade = _ridge(B2, s_a, prior_grade, reg)
    res2 = s_a - B2 @ grade
    c1, n1, r1 = _cell_report(B1, res1)
    c2, n2, r2 = _cell_report(B2, res2)
    params = table_parameters(comp, grade)
    report: dict[str, Any] = {
        "runs": len(flat) + len(hill),
        "skipped_runs": skipped,
        "samples_compensation": int(da_f.size),
        "samples_grade": int(s_a.size),
        "rms_compensation_mps2": float(np.sqrt(np.mean(res1**2))),
        "rms_grade_sin": float(np.sqrt(np.mean(res2**2))),
        "max_abs_grade_residual_sin": float(np.max(np.abs(res2))),
        "compensation_cells": {
            "mass_axis_kg": mx.tolist(),
            "acc0_axis_mps2": ay.tolist(),
            "coverage": c1.reshape(ay.size, mx.size).round(1).tolist(),
            "samples": n1.reshape(ay.size, mx.size).tolist(),
            "rms_residual_mps2": [
                [None if not np.isfinite(v) else round(float(v), 4) for v in row]
                for row in r1.reshape(ay.size, mx.size)
            ],
        },
        "grade_cells": {
            "dacc_axis_mps2": gx.tolist(),
            "coverage": c2.round(1).tolist(),
            "samples": n2.tolist(),
            "rms_residual_sin": [None if not np.isfinite(v) else round(float(v), 5) for v in r2],
        },
        "uncovered_cells": int(np.sum(n1 == 0) + np.sum(n2 == 0)),
    }
    result = AutocalResult(parameters=params, comp_mps2=comp, grade_sin=grade, report=report)
    if validate:
        report["validation"] = validate_tables(result, cal)
    report["elapsed_s"] = round(time.perf_counter() - t0, 2)
    return result


def validate_tables(
    result: AutocalResult, cal, *, scenario: str = "estimator-hill", mass_kg: float = 12_500.0, seed: int = 1000
) -> dict[str, Any]:
    """Gradient error of the fitted tables on a run outside the sweep (a ramped hill, another mass)."""
    from backend.sim import simulate
    from backend.sim.estimation_metrics import mass_convergence_index

    e2 = cal.estimator._replace(
        comp_dacc_mps2=np.ascontiguousarray(result.comp_mps2), grade_sin=np.ascontiguousarray(result.grade_sin)
    )
    cal2 = cal._replace(estimator=e2)
    tr = simulate(scenario, mass_kg=mass_kg, seed=seed, calibration=cal2).trace
    i0 = mass_convergence_index(tr["mass_est_kg"], tr["mass_kg"]) or 0
    err = tr["grade_sin_est_table"][i0:] - tr["grade_sin"][i0:]
    err = err[np.isfinite(err)]  # what the table method published (NaN: not yet known)
    return {
        "scenario": scenario,
        "mass_kg": mass_kg,
        "seed": seed,
        "from_s": round(i0 * 0.01, 2),
        "max_abs_error_sin": float(np.max(np.abs(err))),
        "rms_error_sin": float(np.sqrt(np.mean(err**2))),
    }


def defaults_source(result: AutocalResult) -> str:
    """Python literals of the fitted tables, to paste into ``estimator_tables._AUTOCAL_*``."""
    comp = "(\n" + "".join(f"    ({', '.join(f'{v:.5f}' for v in row)}),\n" for row in result.comp_mps2) + ")"
    grade = "(" + ", ".join(f"{v:.5f}" for v in result.grade_sin) + ")"
    return f"_AUTOCAL_COMP = {comp}\n_AUTOCAL_GRADE = {grade}\n"


def cli_main(argv: list[str], save: Callable[..., Any] | None = None) -> int:
    """``shiftcal autocal``: fit the gradient tables; print the report; optionally save a version.

    ``save(result, name, database_url=..., author=..., base_version=...)`` stores the result for ``--save``
    (``backend.services.autocal.save_version``, passed in by ``shiftcal``); without it ``--save`` is refused.
    """
    ap = argparse.ArgumentParser(prog="shiftcal autocal", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sweep (a few seconds)")
    ap.add_argument("--seed", type=int, default=0, help="noise seed of the first run")
    ap.add_argument("--masses", type=str, default=None, help="comma-separated masses, kg")
    ap.add_argument("--grades", type=str, default=None, help="comma-separated sin α of the hill runs")
    ap.add_argument("--pedals", type=str, default=None, help="comma-separated pedal levels, %%")
    ap.add_argument("--json", action="store_true", help="print the full report as JSON")
    ap.add_argument("--save", metavar="NAME", help="store the tables as a new version of calibration NAME")
    ap.add_argument("--db", default=None, help="database URL (default: SHIFTCAL_DATABASE_URL / settings)")
    ap.add_argument("--base-version", type=int, default=None, help="base version (default: head)")
    ap.add_argument("--author", default="autocal")
    ap.add_argument("--print-defaults", action="store_true", help="print the tables as Python literals")
    args = ap.parse_args(argv)
    if args.save and save is None:
        print("shiftcal autocal: --save needs the calibration store; run it as 'shiftcal autocal'", file=sys.stderr)
        return 2
    base = QUICK_SWEEP if args.quick else SweepSpec()

    def floats(s, name):
        try:
            return tuple(float(v) for v in s.split(","))
        except ValueError:
            raise ValueError(f"--{name}: expected comma-separated numbers, got {s!r}") from None

    try:
        spec = SweepSpec(
            masses_kg=floats(args.masses, "masses") if args.masses else base.masses_kg,
            grades_sin=floats(args.grades, "grades") if args.grades else base.grades_sin,
            pedals_pct=floats(args.pedals, "pedals") if args.pedals else base.pedals_pct,
            duration_s=base.duration_s,
            seed=args.seed,
        )
        result = autocal(spec)
    except ValueError as exc:
        print(f"shiftcal autocal: {exc}", file=sys.stderr)
        return 2
    rep = result.report
    if args.json:
        print(json.dumps(rep))
    else:
        print(f"autocal: {rep['runs']} runs, {rep['samples_grade']} samples, {rep['elapsed_s']} s")
        print(
            f"  compensation rms residual {rep['rms_compensation_mps2']:.4f} m/s², "
            f"gradient rms residual {rep['rms_grade_sin']:.5f} sin α, uncovered cells {rep['uncovered_cells']}"
        )
        v = rep.get("validation")
        if v:
            print(
                f"  validation {v['scenario']} {v['mass_kg']:.0f} kg seed {v['seed']}: "
                f"max |err| {v['max_abs_error_sin']:.4f}, rms {v['rms_error_sin']:.4f} sin α"
            )
        print(
            "  GEST_GradeTable_sin:",
            " ".join(
                f"{x:g}:{y:.4f}" for x, y in zip(rep["grade_cells"]["dacc_axis_mps2"], result.grade_sin, strict=True)
            ),
        )
    if args.print_defaults:
        print(defaults_source(result))
    if args.save and save is not None:  # (refused above without a saver)
        try:
            info = save(result, args.save, database_url=args.db, author=args.author, base_version=args.base_version)
        except Exception as exc:  # store errors carry their own messages
            print(f"shiftcal autocal: could not save: {exc}", file=sys.stderr)
            return 1
        print(f"  saved as {args.save} version {getattr(info, 'number', info)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(cli_main(sys.argv[1:]))
