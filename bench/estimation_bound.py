"""Cramér–Rao bound on the mass from the first seconds of a launch (issue 10, goals 2–4).

For a window of a simulated drive it prints the smallest standard deviation that *any* unbiased
estimator of the truck's mass can reach from what the TCU sees, given the sensor noise model
(``SensorParams``) and the excitation actually present in the window (the plant's traction and brake
force per step, gear and shift phase, drag). Two bounds are printed:

``launch`` (the bound that counts)
    The launch from standstill as it is: Eq. 1 with the rotating masses and the Coulomb forces
    (rolling resistance and brake hold a stopped truck), so the speed is exactly zero until the drive
    force exceeds the road load, ``F(t₀) = m·ℓ`` with ``ℓ = g·(f·cos α + sin α)``. Parameters
    ``(m, sin α)``, the road **constant over the window** (an assumption in the estimator's favour),
    plus optionally the torque delay as a nuisance parameter with a prior σ. Noise: the speed
    sensor's white noise and quantisation, and the torque signal's white noise, which integrates into
    the speed as a random walk; the Fisher information is ``Jᵀ·C⁻¹·J`` with that full covariance
    ``C`` (generalised least squares), plus the priors.

``free start`` (the bound the previous release printed, kept for comparison)
    The window starts only once the speed sensor reads 0.5 km/h, the start speed is a free parameter,
    and only the speed noise counts. It throws the breakaway away — the information that the truck
    was standing and started when the force passed the road load — and so it overstated what a gentle
    launch hides (``hill-10deg`` at 22 t: 3.8 % instead of about 1.3 %).

``acc b …`` (what would lift the bound)
    The launch bound with one more signal, which the TCU's sensor set does not have: a longitudinal
    accelerometer on the chassis reading ``a + g·sin α + b`` (σ 0.05 m/s² per sample), its constant bias
    ``b`` known to 0.02 or 0.005 m/s² (a bias is a gradient offset of ``b/g``, so only a bias learnt over
    the drive helps). The torque noise that drives the speed's random walk is the model's acceleration
    error too; the joint covariance of speed and accelerometer samples carries that.

A goal "within 2 %" needs about ``σ_m ≤ 1 %`` (2σ) to be met in most runs; ``σ_m > 2 %`` means it is
missed in more than a third of the runs by every estimator.

    python bench/estimation_bound.py [--seeds N] [--efficiency] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): seed 0, 14.4 t, one load-change case, then
the ``--efficiency`` table for ``stop-and-go`` at 14.4 t.
"""

from __future__ import annotations

import argparse

import numpy as np

from backend.sim import simulate
from backend.sim.scenarios import Scenario
from backend.tcu.calibration import default_calibration
from backend.tcu.launch_fit import (
    _B_F,
    _B_FB,
    _B_J0,
    _B_J1,
    _B_MR,
    _B_OUT,
    _B_TMP,
    _H,
    LF_STATE_SIZE,
    _simulate,
    _smooth_force,
)
from backend.tcu.measurement import PH_DISENGAGE, PH_SELECT, PH_SYNC
from backend.truck.motor import PAPER_MOTOR
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

G = 9.81
MASSES_KG = (6800.0, 10000.0, 14400.0, 18000.0, 22000.0)
# the accelerometer of the "what would lift the bound" columns: white noise per sample, and the biases
# known to these σ (m/s²)
ACCEL_STD_MPS2 = 0.05
ACCEL_BIAS_STDS_MPS2 = (0.02, 0.005)


def rotating_mass_kg(
    gear: np.ndarray, phase: np.ndarray, veh=PAPER_VEHICLE, rotor_kgm2: float = PAPER_MOTOR.inertia_kgm2
) -> np.ndarray:
    """Equivalent rotating mass per step (kg) of the plant: rotor × ratio² and wheels in gear, wheels in
    neutral."""
    rw2 = veh.wheel_radius_m**2
    ratio = np.asarray(veh.gear_ratios)[np.clip(gear.astype(int), 1, 3) - 1] * veh.final_drive
    neutral = (phase == PH_DISENGAGE) | (phase == PH_SELECT) | (phase == PH_SYNC)
    return np.where(neutral, 0.0, rotor_kgm2 * ratio**2 / rw2) + veh.wheel_inertia_kgm2 / rw2


def _speed_var(sensors) -> float:
    return (sensors.speed_noise_kmh / 3.6) ** 2 + (sensors.speed_resolution_kmh / 3.6) ** 2 / 12.0


def launch_bound(
    tr: dict,
    i0: int,
    i1: int,
    sensors=DEFAULT_SENSORS,
    delay_std_s: float = 0.0,
    grade_prior_std: float | None = None,
    veh=None,
    accel_std_mps2: float | None = None,
    accel_bias_std_mps2: float = 0.05,
) -> float:
    """Relative 1σ Cramér–Rao bound on the mass of a launch from standstill, samples ``i0..i1``.

    Parameters
    ----------
    tr : dict
        A simulation trace (plant truth: ``mass_kg``, ``grade_sin``, ``wheel_force_n``, ``brake_force_n``,
        ``gear``, ``shift_phase``); the truck must stand at ``i0``.
    i0, i1 : int
        First and last sample of the window.
    sensors : SensorParams
        Speed noise σ and quantisation, torque noise σ (Nm) of the TCU's inputs.
    delay_std_s : float
        Prior σ of the torque delay, s (0: the delay is known).
    grade_prior_std : float, optional
        Prior σ of sin α (None: nothing known of the road).
    veh : VehicleModel, optional
        The TCU's nominal vehicle model (default: ``paper-default``'s).
    accel_std_mps2 : float, optional
        A signal the TCU does not have (what would lift the bound): a longitudinal accelerometer on the
        chassis, as electronic braking / stability units carry, reading ``a + g·sin α + b`` each sample
        with white noise of this σ (m/s²). None: no accelerometer.
    accel_bias_std_mps2 : float
        Prior σ of its unknown constant bias ``b``, m/s² (a bias is a gradient offset of ``b/g``).

    Returns
    -------
    float
        σ_m / m (``inf``: not identifiable).
    """
    veh = default_calibration().vehicle if veh is None else veh
    n = i1 - i0
    dt = float(tr["t_s"][1] - tr["t_s"][0])
    m = float(tr["mass_kg"][i0])
    s_true = float(tr["grade_sin"][i0])
    gear = np.asarray(tr["gear"][i0:i1])
    phase = np.asarray(tr["shift_phase"][i0:i1])
    mr = rotating_mass_kg(gear, phase)
    st = np.zeros(LF_STATE_SIZE)
    st[_H - 1] = dt
    st[_B_F : _B_F + n] = tr["wheel_force_n"][i0:i1]
    st[_B_FB : _B_FB + n] = tr["brake_force_n"][i0:i1] if "brake_force_n" in tr else 0.0
    st[_B_MR : _B_MR + n] = mr
    _smooth_force(st, n)  # the standstill test's force (the true one is smooth: no change but at the ends)
    _simulate(st, veh, n, m, s_true, 0, 1.0, _B_OUT, True)
    v = st[_B_OUT : _B_OUT + n].copy()
    cols = [st[_B_J0 : _B_J0 + n].copy(), st[_B_J1 : _B_J1 + n].copy()]
    prior = [0.0, 0.0 if grade_prior_std is None else 1.0 / grade_prior_std**2]
    if delay_std_s > 0.0:
        _simulate(st, veh, n, m, s_true, 1, 1.0, _B_TMP, False)
        cols.append((st[_B_TMP : _B_TMP + n] - v) / dt)
        prior.append(1.0 / delay_std_s**2)
    jac = np.column_stack(cols)
    # noise: white speed noise + the random walk the torque noise integrates into the speed
    ratio = np.asarray(veh.gear_ratios)[np.clip(gear.astype(int), 1, 3) - 1] * veh.final_drive
    neutral = (phase == PH_DISENGAGE) | (phase == PH_SELECT) | (phase == PH_SYNC)
    f_sd = np.where(neutral, 0.0, sensors.torque_noise_nm * ratio * veh.driveline_eff / veh.wheel_radius_m)
    moving = (v > 0.0) | (np.concatenate((v[1:], [0.0])) > 0.0)
    q = np.where(moving, (f_sd * dt / (m + mr)) ** 2, 0.0)
    cq = np.concatenate(([0.0], np.cumsum(q)[:-1]))  # Var of the walk at sample k: Σ_{j<k} q_j
    idx = np.arange(n)
    cov = cq[np.minimum.outer(idx, idx)] + _speed_var(sensors) * np.eye(n)
    if accel_std_mps2 is not None:
        # the accelerometer's samples y_k = (v_{k+1} − v_k)/dt + g·sin α + b: their Jacobian from the
        # speed's, a column for the bias (speed rows 0), and the joint noise: the torque noise e_k that
        # drives the speed's walk is the model's acceleration error at sample k (cov(W_k, A_l) = q_l/dt
        # for l < k), plus the accelerometer's own white noise
        na = n - 1
        jac_a = np.diff(jac, axis=0) / dt
        jac_a[:, 1] += G  # ∂y/∂ sin α: the gravity the accelerometer feels
        jac = np.vstack([np.column_stack([jac, np.zeros(n)]), np.column_stack([jac_a, np.ones(na)])])
        prior.append(1.0 / accel_bias_std_mps2**2)
        c_va = np.where(np.arange(na)[None, :] < idx[:, None], q[None, :na] / dt, 0.0)  # speed k × acc l
        c_aa = np.diag(q[:na] / dt**2 + accel_std_mps2**2)
        cov = np.block([[cov, c_va], [c_va.T, c_aa]])
    chol = np.linalg.cholesky(cov)
    w = np.linalg.solve(chol, jac)
    info = w.T @ w + np.diag(prior)
    scale = np.diag([m] + [1.0] * (info.shape[0] - 1))
    info_s = scale @ info @ scale
    if np.linalg.cond(info_s) > 1e12:
        return float("inf")
    c = np.linalg.inv(info_s)
    return float(np.sqrt(c[0, 0]))


def mass_bound(tr: dict, i0: int, i1: int, ell_prior_std: float | None = None, sensors=DEFAULT_SENSORS) -> float:
    """The "free start" bound (previous release): relative 1σ bound on the mass from samples ``i0..i1``
    with the start speed free, the road load ℓ constant and only the speed noise.

    Parameters ``(v0, m, ℓ)``; ``J = Σ_k g_k·g_kᵀ/σ²`` with ``g_k = ∂v_k/∂(v0, m, ℓ)``, plus ``1/σ_ℓ²``
    where the road load is known before the window. ``ell_prior_std`` in m/s² (None: no prior, 0:
    known exactly). Returns σ_m / m.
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
    J = gk.T @ gk / _speed_var(sensors)
    if ell_prior_std is not None:
        if ell_prior_std <= 0.0:
            J = J[:2, :2]  # ℓ known exactly
        else:
            J[2, 2] += 1.0 / ell_prior_std**2
    if np.linalg.cond(J) > 1e15:
        return float("inf")  # not identifiable (a constant force with the road load unknown)
    cov = np.linalg.inv(J)
    return float(np.sqrt(cov[1, 1]) / m) if cov[1, 1] > 0.0 else float("inf")


def first_moving(tr, start_s=0.0, kmh=0.5):
    """First sample at or after ``start_s`` with the true speed above ``kmh``."""
    t = tr["t_s"]
    idx = np.nonzero((tr["speed_kmh"] > kmh) & (t >= start_s))[0]
    return int(idx[0])


def standstill_start(tr, start_s=0.0):
    """The sample from which a launch window runs: the last one at standstill without pedal before the
    truck moves (after ``start_s``), or ``start_s`` itself."""
    t = tr["t_s"]
    mv = first_moving(tr, start_s, kmh=0.0)
    i_s = int(np.searchsorted(t, start_s))
    still = np.nonzero((tr["pedal_pct"][i_s:mv] <= 0.0) & (tr["speed_kmh"][i_s:mv] == 0.0))[0]
    return i_s + int(still[-1]) if still.size else i_s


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


def bound_reaches_s(tr, level=0.01, delay_std_s=0.02, step_s=0.1, longest_s=9.0) -> float | None:
    """Time after the truck passes 0.5 km/h at which the launch bound (the calibrated delay σ) first
    falls to ``level`` (relative 1σ), or None within ``longest_s``."""
    dt = float(tr["t_s"][1] - tr["t_s"][0])
    i0 = standstill_start(tr)
    mv = first_moving(tr, kmh=0.0)
    mv5 = first_moving(tr, kmh=0.5)
    for w in np.arange(3.0, longest_s + 1e-9, step_s):
        if launch_bound(tr, i0, mv + int(round(w / dt)), delay_std_s=delay_std_s) <= level:
            return float(w - (mv5 - mv) * dt)
    return None


def efficiency(seeds: int, masses=(6800.0, 14400.0, 22000.0), drives=("stop-and-go", "hill-40kmh")) -> int:
    """How close the estimator comes to the bound on the driver launches: the time the bound first
    allows a 1σ of 1 % (what "within 2 %" needs) against the time the estimator is within ±2 % for good
    (``mass_time_to_2pct_after_moving_s``), both from 0.5 km/h."""
    print("driver launches: bound ≤ 1 % (delay σ 20 ms) vs the estimator within ±2 %, s after 0.5 km/h")
    lags = []
    for scn in drives:
        for mass in masses:
            for seed in range(seeds):
                r = simulate(scn, mass_kg=mass, seed=seed)
                t1 = bound_reaches_s(r.trace)
                t2 = r.metrics["mass_time_to_2pct_after_moving_s"]
                lag = None if t1 is None or t2 is None else t2 - t1
                if lag is not None:
                    lags.append(lag)
                print(
                    f"  {scn:12s} {mass / 1000:5.1f} t  seed {seed}: bound {t1 if t1 is not None else float('nan'):5.1f} s"
                    f"  estimator {t2 if t2 is not None else float('nan'):6.2f} s  lag {lag if lag is not None else float('nan'):+6.2f} s"
                )
    lags_a = np.array(lags)
    print(
        f"  lag median {np.median(lags_a):+.2f} s; within 1 s of the bound in {np.sum(lags_a <= 1.0)} of {lags_a.size} runs"
    )
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument(
        "--efficiency",
        action="store_true",
        help="only: when the bound first reaches 1 %% on the driver launches, against the estimator's ±2 %% time",
    )
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: one seed, mass and load change")
    args = ap.parse_args()
    masses = (14400.0,) if args.smoke else MASSES_KG
    if args.smoke:
        args.seeds = 1
    if args.efficiency:
        return efficiency(args.seeds, *((masses, ("stop-and-go",)) if args.smoke else ()))
    dt = 0.01
    print("1σ Cramér–Rao bound on the mass, % (road constant over the window)")
    print("  launch: from standstill, breakaway, speed + torque noise; delay known / σ 3 ms / σ 20 ms")
    print("  free start: the previous release's bound (from 0.5 km/h, start speed free, speed noise only)")
    print(
        "  acc b 0.02 / acc b 0.005: with a signal the TCU does not have, a longitudinal accelerometer (σ 0.05 m/s² "
        "per sample, its bias known to 0.02 / 0.005 m/s²), delay known\n"
    )
    for scn, window_s, label in (
        ("hill-10deg", None, "hill-10deg, to 5 s (the hill begins)"),
        ("stop-and-go", 4.0, "driver launch stop-and-go, 4 s after moving"),
        ("hill-40kmh", 4.0, "driver launch hill-40kmh, 4 s after moving"),
    ):
        print(f"## {label}")
        print("  mass    seed   launch  σd 3 ms  σd 20 ms free start acc b 0.02 acc b 0.005")
        for mass in masses:
            for seed in range(args.seeds):
                tr = simulate(scn, mass_kg=mass, seed=seed).trace
                i0 = standstill_start(tr)
                mv = first_moving(tr, kmh=0.0)
                i1 = int(round(5.0 / dt)) if window_s is None else mv + int(round(window_s / dt))
                row = [100.0 * launch_bound(tr, i0, i1, delay_std_s=d) for d in (0.0, 0.003, 0.02)]
                row.append(100.0 * mass_bound(tr, first_moving(tr), i1))
                row += [
                    100.0 * launch_bound(tr, i0, i1, accel_std_mps2=ACCEL_STD_MPS2, accel_bias_std_mps2=b)
                    for b in ACCEL_BIAS_STDS_MPS2
                ]
                print(f"  {mass / 1000:5.1f} t  {seed:3d} " + "".join(f"{b:9.2f}" for b in row))
    print(
        "\n## relaunch after a load change at a stop, 3 s after moving, by the prior on sin α at the stop "
        "(the filter knows about 0.008 after braking to a stop); delay known, and last: 0.008 with the delay's "
        "σ 20 ms (MEST_TorqueDelayStd_s); then 0.008 with the accelerometer above (bias known to 0.02 / 0.005 m/s²)"
    )
    priors = (None, 0.008, 0.003, 0.001)
    print(
        "  case                    seed "
        + "".join(f"{'none' if p is None else p:>9}" for p in priors)
        + "  σd 20 ms acc b 0.02 acc b 0.005"
    )
    cases = ((22000.0, 8000.0, 0.0), (8000.0, 22000.0, 0.0), (22000.0, 8000.0, 0.05), (8000.0, 22000.0, 0.05))
    for m0, m1, g in cases[:1] if args.smoke else cases:
        for seed in range(args.seeds):
            tr = simulate(_lc(m0, m1, g), seed=seed).trace
            i0 = standstill_start(tr, start_s=40.0)
            i1 = first_moving(tr, start_s=40.0, kmh=0.0) + int(3.0 / dt)
            vals = [100.0 * launch_bound(tr, i0, i1, grade_prior_std=p) for p in priors]
            vals.append(100.0 * launch_bound(tr, i0, i1, grade_prior_std=0.008, delay_std_s=0.02))
            vals += [
                100.0
                * launch_bound(tr, i0, i1, grade_prior_std=0.008, accel_std_mps2=ACCEL_STD_MPS2, accel_bias_std_mps2=b)
                for b in ACCEL_BIAS_STDS_MPS2
            ]
            print(
                f"  {m0 / 1000:.0f}->{m1 / 1000:.0f} t on {g:.2f} sin  {seed:4d} " + "".join(f"{x:9.2f}" for x in vals)
            )
    if args.smoke:
        print()
        efficiency(1, masses, ("stop-and-go",))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
