"""Cramér–Rao bound on the mass from the first seconds of a launch (issue 10, goals 2–4).

For a window of a simulated drive it prints the smallest standard deviation that *any* unbiased
estimator of the truck's mass can reach from the output-shaft speed, given:

- the sensor noise model the TCU works with (``SensorParams``: speed noise σ per 10 ms sample and its
  quantisation, as white noise);
- the excitation actually present in the window: the plant's traction force per step
  (``wheel_force_n``; the torque signal is taken as exact, which only lowers the bound), the gear
  and shift phase (rotating mass per gear, none of the rotor in neutral), the aerodynamic drag;
- Eq. 1 with rotating masses, ``(m + m_rot)·a = F − F_air − m·ℓ``, with ``ℓ = g·(f·cos α + sin α)``
  **constant over the window** (the road cannot change: an assumption in the estimator's favour, so
  the bound is optimistic) and the start speed unknown.

Parameters ``(v0, m, ℓ)``; the Fisher information is ``J = Σ_k g_k·g_kᵀ/σ²`` with ``g_k = ∂v_k/∂(v0, m, ℓ)``
at the true values, plus a prior ``1/σ_ℓ²`` on ℓ where the road load is known before the window (a
relaunch at the place where the truck stopped). ``σ_m = √(J⁻¹)_mm`` is the 1σ of the best unbiased
estimator. A goal "within 2 %" needs about ``σ_m ≤ 1 %`` (2σ) to be met in most runs; ``σ_m > 2 %``
means it is missed in more than a third of the runs by every estimator.

    python bench/estimation_bound.py [--seeds N]
"""

from __future__ import annotations

import argparse

import numpy as np

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.measurement import PH_DISENGAGE, PH_SELECT, PH_SYNC
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

G = 9.81
MASSES_KG = (6800.0, 10000.0, 14400.0, 18000.0, 22000.0)


def rotating_mass_kg(gear: np.ndarray, phase: np.ndarray, veh=PAPER_VEHICLE, rotor_kgm2: float = 0.35) -> np.ndarray:
    """Equivalent rotating mass per step (kg): rotor × ratio² and wheels in gear, wheels in neutral."""
    rw2 = veh.wheel_radius_m**2
    ratio = np.asarray(veh.gear_ratios)[np.clip(gear.astype(int), 1, 3) - 1] * veh.final_drive
    neutral = (phase == PH_DISENGAGE) | (phase == PH_SELECT) | (phase == PH_SYNC)
    return np.where(neutral, 0.0, rotor_kgm2 * ratio**2 / rw2) + veh.wheel_inertia_kgm2 / rw2


def mass_bound(tr: dict, i0: int, i1: int, ell_prior_std: float | None = None, sensors=DEFAULT_SENSORS) -> float:
    """Relative 1σ Cramér–Rao bound on the mass from samples ``i0..i1`` of trace ``tr``.

    Parameters
    ----------
    tr : dict
        A simulation trace (plant truth: ``mass_kg``, ``grade_sin``, ``wheel_force_n``, ``speed_kmh``,
        ``gear``, ``shift_phase``).
    i0, i1 : int
        First and last sample of the window.
    ell_prior_std : float, optional
        Standard deviation of a prior on the road load ℓ, m/s² (None: no prior).
    sensors : SensorParams

    Returns
    -------
    float
        σ_m / m.
    """
    dt = float(tr["t_s"][1] - tr["t_s"][0])
    sl = slice(i0, i1)
    m = float(tr["mass_kg"][i0])
    s = float(tr["grade_sin"][i0])
    veh = PAPER_VEHICLE
    ell = G * (veh.roll_coeff * np.sqrt(1.0 - s * s) + s)
    v = tr["speed_kmh"][sl] / 3.6
    f = tr["wheel_force_n"][sl] - 0.5 * veh.air_density_kgpm3 * veh.drag_coeff * veh.frontal_area_m2 * v * np.abs(v)
    mr = rotating_mass_kg(tr["gear"][sl], tr["shift_phase"][sl], veh)
    den = (m + mr) ** 2
    # v_k = v0 + Σ_{j<k} dt·(F_j − m·ℓ)/(m + mr_j)
    dm = np.concatenate(([0.0], np.cumsum(dt * (-ell * mr - f) / den)[:-1]))
    dl = np.concatenate(([0.0], np.cumsum(-dt * m / (m + mr))[:-1]))
    gk = np.column_stack([np.ones_like(dm), dm, dl])
    var = (sensors.speed_noise_kmh / 3.6) ** 2 + (sensors.speed_resolution_kmh / 3.6) ** 2 / 12.0
    J = gk.T @ gk / var
    if ell_prior_std is not None:
        if ell_prior_std <= 0.0:
            J = J[:2, :2]  # ℓ known exactly
        else:
            J[2, 2] += 1.0 / ell_prior_std**2
    if np.linalg.cond(J) > 1e15:
        return float("inf")  # not identifiable (a constant force with the road load unknown)
    cov = np.linalg.inv(J)
    return float(np.sqrt(cov[1, 1]) / m) if cov[1, 1] > 0.0 else float("inf")


def _first_moving(tr, start_s=0.0, kmh=0.5):
    t = tr["t_s"]
    idx = np.nonzero((tr["speed_kmh"] > kmh) & (t >= start_s))[0]
    return int(idx[0])


def _lc(m0, m1, g):
    return Scenario.custom(
        duration_s=75.0,
        mass_kg=m0,
        grade_t_s=(0.0,),
        grade_sin=(g,),
        target_t_s=(0.0, 2.0, 14.0, 20.0, 27.0, 47.0, 61.0, 75.0),
        target_speed_kmh=(0.0, 0.0, 30.0, 30.0, 0.0, 0.0, 40.0, 40.0),
        load_changes=((37.0, m1),),
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    dt = 0.01
    print("1σ Cramér–Rao bound on the mass, % (road load constant over the window; torque exact)\n")
    for scn, window_s, label in (
        ("stop-and-go", 4.0, "driver launch stop-and-go, 4 s after moving"),
        ("hill-40kmh", 4.0, "driver launch hill-40kmh, 4 s after moving"),
        ("hill-10deg", None, "hill-10deg, from moving to 5 s (before the hill)"),
    ):
        print(f"## {label}")
        for mass in MASSES_KG:
            row = []
            for seed in range(args.seeds):
                tr = simulate(scn, mass_kg=mass, seed=seed).trace
                i0 = _first_moving(tr)
                i1 = int(5.0 / dt) if window_s is None else i0 + int(window_s / dt)
                row.append(100.0 * mass_bound(tr, i0, i1))
            print(f"  {mass / 1000:5.1f} t  " + "  ".join(f"seed {s}: {b:6.2f}" for s, b in enumerate(row)))
    print(
        "\n## relaunch after a load change at a stop, 3 s after moving, by the prior on the road load ℓ "
        "at the stop (m/s²; 0.01 m/s² ≈ 0.001 sin α)"
    )
    priors = (None, 0.03, 0.01, 0.003, 0.0)
    print("  case                    seed " + "".join(f"{'none' if p is None else p:>9}" for p in priors))
    for m0, m1, g in ((22000.0, 8000.0, 0.0), (8000.0, 22000.0, 0.0), (22000.0, 8000.0, 0.05), (8000.0, 22000.0, 0.05)):
        for seed in range(args.seeds):
            tr = simulate(_lc(m0, m1, g), seed=seed).trace
            i0 = _first_moving(tr, start_s=40.0)
            i1 = i0 + int(3.0 / dt)
            vals = [100.0 * mass_bound(tr, i0, i1, p) for p in priors]
            print(
                f"  {m0 / 1000:.0f}->{m1 / 1000:.0f} t on {g:.2f} sin  {seed:4d} " + "".join(f"{x:9.2f}" for x in vals)
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
