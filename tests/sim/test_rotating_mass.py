"""Rotating masses (δ per gear), the per-step plant mass and the friction-brake force in the trace.

Expected values are computed here from Table 1, the rotor's 0.35 kg·m² and the documented wheel and axle
inertia, independently of the simulator's code.
"""

import math

import numpy as np
import pytest

from backend.sim import Scenario, kernel, simulate
from backend.sim.battery import PAPER_BATTERY
from backend.sim.driver import DEFAULT_DRIVER
from backend.tcu.calibration import from_dataset
from backend.truck.motor import PAPER_MOTOR
from backend.truck.sensors import DEFAULT_SENSORS, noise_samples
from backend.truck.vehicle import PAPER_VEHICLE
from tests.sim.test_physics import held_in_gear

G = 9.81
RW = 0.512
RATIOS = (55.75, 32.7, 13.68)
ETA = 0.92
F_ROLL = 0.0041
CDA_RHO = 0.56 * 7.92 * 1.225
J_ROTOR = 0.35
J_WHEELS = 100.0
BRAKE_NM = 36_000.0
NEUTRAL_PHASES = (2, 3, 4)


def inertial_mass_kg(mass_kg, gear):
    ratio = RATIOS[gear - 1] if gear else 0.0
    return mass_kg + J_ROTOR * ratio**2 / RW**2 + J_WHEELS / RW**2


def expected_accel(tr, k):
    """Eq. 1 with δ·m for step ``k`` of a moving truck, from the trace's inputs."""
    v = tr["speed_kmh"][k] / 3.6
    m = tr["mass_kg"][k]
    sin_a = tr["grade_sin"][k]
    neutral = tr["shift_phase"][k] in NEUTRAL_PHASES
    gear = 0 if neutral else int(tr["gear"][k])
    torque = 0.0 if neutral else tr["motor_torque_nm"][k]
    ratio = RATIOS[gear - 1] if gear else 0.0
    wheel = torque * ratio * ETA / RW if torque >= 0 else torque * ratio / (ETA * RW)
    brake = tr["brake_force_n"][k]  # the friction brake (the motor brakes through ``torque``)
    resist = m * G * (F_ROLL * math.sqrt(1 - sin_a**2) + sin_a) + 0.5 * CDA_RHO * v * abs(v) + brake
    return (wheel - resist) / inertial_mass_kg(m, gear)


def test_documented_equivalent_masses_of_the_rotor():
    """DOMAIN.md: the rotor adds ≈ 4,150 / 1,430 / 250 kg in 1st / 2nd / 3rd; wheels a few hundred kg."""
    rotor = [inertial_mass_kg(0.0, g) - inertial_mass_kg(0.0, 0) for g in (1, 2, 3)]
    np.testing.assert_allclose(rotor, [4150, 1430, 250], rtol=0.01)
    assert PAPER_VEHICLE.wheel_inertia_kgm2 == J_WHEELS
    assert PAPER_MOTOR.inertia_kgm2 == J_ROTOR
    assert 200 < inertial_mass_kg(0.0, 0) < 600


@pytest.mark.parametrize("gear", [1, 2, 3])
@pytest.mark.parametrize("mass_kg", [6_800.0, 22_000.0])
def test_acceleration_in_each_gear_is_force_over_equivalent_mass(gear, mass_kg):
    scn = Scenario.custom(
        duration_s=40.0,
        mass_kg=mass_kg,
        grade_t_s=[0.0, 20.0, 30.0],
        grade_sin=[0.0, 0.0, 0.04],
        pedal_t_s=[0.0, 2.0, 20.0, 25.0],
        pedal_pct=[0.0, 70.0, 70.0, 40.0],
    )
    tr = simulate(scn, noise=False, calibration=held_in_gear(gear)).trace
    moving = (tr["speed_kmh"] > 0.5) & (tr["gear"] == gear) & (tr["shift_phase"] == 0)
    assert moving.sum() > 500
    idx = np.nonzero(moving)[0]
    got = tr["accel_mps2"][idx]
    want = np.array([expected_accel(tr, k) for k in idx])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # δ matters: the same force over m alone would be off by the rotor and wheels' share
    assert np.max(np.abs(got)) > 0.05
    delta = inertial_mass_kg(mass_kg, gear) / mass_kg
    assert delta > 1.01


def test_in_neutral_the_rotor_is_decoupled():
    """During the torque interruption (DISENGAGE–SYNC) only the wheels' inertia adds to the mass."""
    tr = simulate("throttle-ramp", noise=False).trace
    neutral = np.isin(tr["shift_phase"], NEUTRAL_PHASES) & (tr["speed_kmh"] > 0.5)
    assert neutral.sum() > 20
    idx = np.nonzero(neutral)[0]
    np.testing.assert_allclose(tr["accel_mps2"][idx], [expected_accel(tr, k) for k in idx], rtol=1e-9, atol=1e-9)
    k = idx[0]
    v = tr["speed_kmh"][k] / 3.6
    resist = 22_000 * G * F_ROLL + 0.5 * CDA_RHO * v * v
    assert tr["accel_mps2"][k] == pytest.approx(-resist / (22_000 + J_WHEELS / RW**2), rel=1e-9)


def _run_kernel(scn, mass_steps_kg, calibration=None):
    """The loop with a per-step plant mass (the scenario plumbing is not part of the plant)."""
    cal = calibration or from_dataset(held_in_gear(1))
    n = scn.n_steps
    t = np.arange(n) * scn.dt_s
    out = np.empty((len(kernel.COLUMNS), n))
    energy = np.zeros(len(kernel.ENERGY_TERMS))
    veh = PAPER_VEHICLE._replace(mass_kg=float(mass_steps_kg[0]))
    sens = DEFAULT_SENSORS._replace(
        speed_noise_kmh=0.0, speed_resolution_kmh=0.0, torque_noise_nm=0.0, torque_resolution_nm=0.0
    )
    kernel.run(
        veh,
        PAPER_MOTOR,
        PAPER_BATTERY,
        sens,
        cal,
        False,
        scn.dt_s,
        scn.grade.sample(t),
        np.asarray(mass_steps_kg, dtype=np.float64),
        scn.pedal.sample(t),
        scn.brake.sample(t),
        noise_samples(0, n),
        out,
        energy,
        False,
        DEFAULT_DRIVER,
        np.zeros(1),
    )
    return dict(zip(kernel.COLUMNS, out, strict=True)), dict(zip(kernel.ENERGY_TERMS, energy, strict=True))


def test_plant_follows_a_per_step_mass_schedule_unloaded_at_a_stop():
    """22 t driven, stopped, unloaded to 8 t at standstill, driven again: the plant uses the true mass."""
    scn = Scenario.custom(
        duration_s=60.0,
        mass_kg=22_000.0,
        grade_t_s=[0.0],
        grade_sin=[0.01],
        pedal_t_s=[0.0, 1.0, 15.0, 15.1, 35.0, 36.0],
        pedal_pct=[0, 60, 60, 0, 0, 60],
        brake_t_s=[0.0, 15.0, 15.5, 35.5, 35.6],
        brake_pct=[0, 0, 80, 80, 0],
    )
    n = scn.n_steps
    t = np.arange(n) * scn.dt_s
    mass = np.where(t < 25.0, 22_000.0, 8_000.0)
    tr, energy = _run_kernel(scn, mass)
    np.testing.assert_array_equal(tr["mass_kg"], mass)
    assert np.all(tr["speed_kmh"][(t > 22.0) & (t < 35.0)] == 0.0)  # the unloading happens at a stop
    for window, m in (((2.0, 14.0), 22_000.0), ((37.0, 59.0), 8_000.0)):
        sel = (t > window[0]) & (t < window[1]) & (tr["speed_kmh"] > 0.5)
        assert sel.sum() > 500
        idx = np.nonzero(sel)[0]
        assert np.all(tr["mass_kg"][idx] == m)
        np.testing.assert_allclose(tr["accel_mps2"][idx], [expected_accel(tr, k) for k in idx], rtol=1e-9, atol=1e-9)
    # the lighter truck accelerates faster on the same pedal from the same speed
    a_loaded = tr["accel_mps2"][np.argmax((t > 1.5) & (tr["speed_kmh"] > 5.0))]
    a_unloaded = tr["accel_mps2"][np.argmax((t > 36.5) & (tr["speed_kmh"] > 5.0))]
    assert a_unloaded > 1.8 * a_loaded
    # the potential energy is counted with the mass of each step
    v = tr["speed_kmh"] / 3.6
    expected_pot = np.sum(mass * G * 0.01 * (v + tr["accel_mps2"] * scn.dt_s / 2)) * scn.dt_s
    assert energy["potential_j"] == pytest.approx(expected_pot, rel=1e-6)


def test_constant_mass_is_the_default_and_matches_a_constant_schedule():
    scn = Scenario.custom(
        duration_s=20.0,
        mass_kg=14_400.0,
        grade_t_s=[0.0],
        grade_sin=[0.02],
        pedal_t_s=[0.0, 2.0],
        pedal_pct=[0.0, 80.0],
    )
    cal = from_dataset(held_in_gear(1))
    r = simulate(scn, noise=False, calibration=cal)
    assert np.all(r.trace["mass_kg"] == 14_400.0)
    tr, _ = _run_kernel(scn, np.full(scn.n_steps, 14_400.0), calibration=cal)
    np.testing.assert_array_equal(tr["speed_kmh"], r.trace["speed_kmh"])


def test_trace_has_the_friction_brake_force():
    """The friction brake gives what regeneration does not: all of the demand in neutral and near standstill."""
    r = simulate("throttle-ramp", noise=False)
    tr = r.trace
    demand = tr["brake_pct"] / 100 * BRAKE_NM / RW
    v_next = tr["speed_kmh"] / 3.6 + tr["accel_mps2"] * r.summary["dt_s"]
    braking = (tr["brake_pct"] > 0) & (tr["speed_kmh"] > 0.0) & (v_next > 1e-9)  # (not the step that stops)
    assert braking.sum() > 100
    assert np.all(tr["brake_force_n"] <= demand + 1e-9)
    neutral = braking & np.isin(tr["shift_phase"], NEUTRAL_PHASES)
    slow = braking & (tr["speed_kmh"] < 2.0)
    assert neutral.sum() > 5 and slow.sum() > 5
    np.testing.assert_allclose(tr["brake_force_n"][neutral | slow], demand[neutral | slow], rtol=1e-12)
    # the brake force decelerates the truck as Eq. 1 says (δ·m in gear or neutral)
    idx = np.nonzero(braking)[0]
    np.testing.assert_allclose(tr["accel_mps2"][idx], [expected_accel(tr, k) for k in idx], rtol=1e-9, atol=1e-9)
    assert np.all(tr["brake_force_n"][tr["brake_pct"] == 0] == 0.0)
