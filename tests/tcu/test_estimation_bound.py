"""The Cramér–Rao bounds of bench/estimation_bound.py.

The free-start bound (the previous release's) is the spread of the best unbiased estimator of its model: on
synthetic launches (Eq. 1 with the rotating mass, white speed noise) a least-squares fit, efficient for this
linear Gaussian model, scatters as much as the bound says. The launch bound, from standstill with the
breakaway and both noises, is below it where the start carries information and grows with each unknown; that
the launch fit reaches it is tested in test_launch_fit.py."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

_SPEC = importlib.util.spec_from_file_location(
    "estimation_bound", Path(__file__).resolve().parents[2] / "bench" / "estimation_bound.py"
)
bound = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bound)

DT = 0.01


def _launch(mass_kg, grade_sin, force_n, v0_mps=1.0):
    """A trace of a launch in 2nd gear under ``force_n`` (N per step), no drag (slow), the plant's Eq. 1."""
    n = force_n.size
    gear = np.full(n, 2.0)
    phase = np.zeros(n)
    mr = bound.rotating_mass_kg(gear, phase)
    veh = PAPER_VEHICLE
    ell = 9.81 * (veh.roll_coeff * np.sqrt(1 - grade_sin**2) + grade_sin)
    v = v0_mps + np.concatenate(([0.0], np.cumsum(DT * (force_n - mass_kg * ell) / (mass_kg + mr))[:-1]))
    # the bound subtracts the drag from the force: add it back so the plant force is what drove v
    drag = 0.5 * veh.air_density_kgpm3 * veh.drag_coeff * veh.frontal_area_m2 * v * np.abs(v)
    return (
        {
            "t_s": np.arange(n) * DT,
            "mass_kg": np.full(n, mass_kg),
            "grade_sin": np.full(n, grade_sin),
            "wheel_force_n": force_n + drag,
            "speed_kmh": v * 3.6,
            "gear": gear,
            "shift_phase": phase,
        },
        mr[0],
        ell,
    )


@pytest.mark.parametrize("mass", [8000.0, 20000.0])
def test_the_bound_is_the_spread_of_a_least_squares_fit(mass):
    n = 300  # 3 s
    t = np.arange(n) * DT
    force = 9000.0 + 6000.0 * t / t[-1] + mass * 0.5
    tr, mr, ell = _launch(mass, 0.03, force)
    rel = bound.mass_bound(tr, 0, n)
    sigma = np.sqrt(
        (DEFAULT_SENSORS.speed_noise_kmh / 3.6) ** 2 + (DEFAULT_SENSORS.speed_resolution_kmh / 3.6) ** 2 / 12
    )
    # v_k = v0 + θ·U_k − b·t_k (θ = 1/(m + m_rot), b = m·ℓ·θ): linear least squares, m = 1/θ − m_rot
    u = np.concatenate(([0.0], np.cumsum(DT * force)[:-1]))
    tt = np.concatenate(([0.0], np.cumsum(np.full(n, DT))[:-1]))
    a = np.column_stack([np.ones(n), u, -tt])
    rng = np.random.default_rng(7)
    est = []
    for _ in range(400):
        y = tr["speed_kmh"] / 3.6 + sigma * rng.standard_normal(n)
        x, *_ = np.linalg.lstsq(a, y, rcond=None)
        est.append(1.0 / x[1] - mr)
    spread = np.std(est) / mass
    assert spread == pytest.approx(rel, rel=0.15), (spread, rel)


def test_a_known_road_load_makes_a_constant_force_launch_informative():
    n = 300
    force = np.full(n, 12000.0)
    tr, _, _ = _launch(10000.0, 0.0, force)
    none = bound.mass_bound(tr, 0, n)
    loose = bound.mass_bound(tr, 0, n, ell_prior_std=0.03)
    tight = bound.mass_bound(tr, 0, n, ell_prior_std=0.01)
    exact = bound.mass_bound(tr, 0, n, ell_prior_std=0.0)
    assert none == float("inf")  # a constant force and an unknown road load: the mass is not identifiable
    assert none > loose > tight > exact
    # with ℓ known to σ_ℓ and a = (F − m·ℓ)/(m + m_rot): σ_m/m ≈ σ_ℓ·(m + m_rot)/(F + ℓ·m_rot)
    m_rot = bound.rotating_mass_kg(np.array([2.0]), np.array([0.0]))[0]
    ell = 9.81 * PAPER_VEHICLE.roll_coeff
    assert tight == pytest.approx(0.01 * (10000.0 + m_rot) / (12000.0 + ell * m_rot), rel=0.05)


# ---- the launch bound: from standstill, with the breakaway, speed and torque noise ----
def _plant_launch(mass_kg, grade_sin):
    """A gentle launch from standstill (pedal 0 → 30 % over 5 s), ideal sensors: the plant's Eq. 1 with the
    Coulomb hold."""
    from backend.sim import simulate
    from backend.sim.scenarios import Scenario

    scn = Scenario.custom(
        duration_s=8.0,
        mass_kg=mass_kg,
        grade_t_s=(0.0,),
        grade_sin=(grade_sin,),
        pedal_t_s=(0.0, 0.5, 5.5),
        pedal_pct=(0.0, 0.0, 30.0),
        id="ramp-launch",
    )
    return simulate(scn, noise=False).trace


def test_the_standstill_carries_information_the_free_start_bound_threw_away():
    """The previous bound started at 0.5 km/h with the start speed free; the truck's standing start and its
    breakaway (it moves when the force passes the road load) carry the mass of a gentle launch."""
    for mass in (8000.0, 22000.0):
        tr = _plant_launch(mass, 0.02)
        i0 = bound.standstill_start(tr)
        i1 = int(5.0 / DT)
        launch = bound.launch_bound(tr, i0, i1, sensors=DEFAULT_SENSORS._replace(torque_noise_nm=0.0))
        free = bound.mass_bound(tr, bound.first_moving(tr), i1)
        assert launch < 0.7 * free, (mass, launch, free)


def test_the_launch_bound_grows_with_each_unknown():
    tr = _plant_launch(14400.0, 0.0)
    i0, i1 = bound.standstill_start(tr), int(5.0 / DT)
    speed_only = bound.launch_bound(tr, i0, i1, sensors=DEFAULT_SENSORS._replace(torque_noise_nm=0.0))
    both = bound.launch_bound(tr, i0, i1)
    delay = bound.launch_bound(tr, i0, i1, delay_std_s=0.02)
    road_known = bound.launch_bound(tr, i0, i1, grade_prior_std=1e-5)
    shorter = bound.launch_bound(tr, i0, int(3.5 / DT))
    assert road_known < both < delay
    assert speed_only < both < shorter
    assert np.isfinite(delay)
