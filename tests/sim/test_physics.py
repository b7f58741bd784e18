"""The plant against physics computed here from Table 1, independently of the simulator's code."""

import math

import numpy as np
import pytest

from backend.sim import Scenario, simulate
from backend.tcu.calibration import default_calibration
from backend.tcu.defaults import paper_default_dataset
from backend.truck.motor import PAPER_MOTOR
from backend.truck.sensors import DEFAULT_SENSORS
from backend.truck.vehicle import PAPER_VEHICLE

G = 9.81
M_TRUCK = 22_000.0
RW = 0.512
RATIOS = (55.75, 32.7, 13.68)
ETA = PAPER_VEHICLE.driveline_eff
F_ROLL = 0.0041
CDA_RHO = 0.56 * 7.92 * 1.225
J_ROTOR = 0.35  # kg·m², the rotor (MotorParams)
J_WHEELS = PAPER_VEHICLE.wheel_inertia_kgm2  # kg·m², wheels and axles at the wheel speed


def inertial_mass_kg(mass_kg, gear):
    """δ·m in ``gear`` (0: neutral, rotor decoupled)."""
    ratio = RATIOS[gear - 1] if gear else 0.0
    return mass_kg + (J_ROTOR * ratio**2 + J_WHEELS) / RW**2


def resistance_n(v_mps, mass_kg, sin_a):
    return mass_kg * G * (F_ROLL * math.sqrt(1 - sin_a**2) + sin_a) + 0.5 * CDA_RHO * v_mps**2


def motor_limit_nm(w_radps):
    w_max = PAPER_MOTOR.max_speed_rpm * math.pi / 30
    t = min(580.0, PAPER_MOTOR.peak_power_w / w_radps) if w_radps > 0 else 580.0
    w_taper = w_max * (1 - PAPER_MOTOR.taper_fraction)
    if w_radps > w_taper:
        t *= max(w_max - w_radps, 0.0) / (w_max - w_taper)
    return t


def traction_n(v_mps, gear, pedal):
    w = v_mps * RATIOS[gear - 1] / RW
    return pedal * motor_limit_nm(w) * RATIOS[gear - 1] * ETA / RW


def equilibrium_speed_mps(gear, pedal, mass_kg, sin_a):
    lo, hi = 0.1, 60.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if traction_n(mid, gear, pedal) > resistance_n(mid, mass_kg, sin_a):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def flat(duration_s, pedal_pct, *, grade_sin=0.0, mass_kg=M_TRUCK, brake=((0.0,), (0.0,))):
    return Scenario.custom(
        duration_s=duration_s,
        mass_kg=mass_kg,
        grade_t_s=[0.0],
        grade_sin=[grade_sin],
        pedal_t_s=[0.0, 2.0],
        pedal_pct=[0.0, pedal_pct],
        brake_t_s=brake[0],
        brake_pct=brake[1],
    )


def held_in_gear(gear):
    """A calibration whose schedule keeps the truck in ``gear`` once there."""
    ds = paper_default_dataset()
    p = ds.parameters
    n = len(p["SHFT_Up12_kmh"].x)
    up12, up23, dn21, dn32 = {1: (500, 600, 0, 1), 2: (0.5, 600, 0, 1), 3: (0.5, 1.0, 0, 0.2)}[gear]
    for name, v in (("SHFT_Up12_kmh", up12), ("SHFT_Up23_kmh", up23), ("SHFT_Dn21_kmh", dn21), ("SHFT_Dn32_kmh", dn32)):
        p[name].values = [float(v)] * n
    for name in ("OVS_Upshift_rpm", "OVS_Hold_rpm", "OVS_DownshiftMax_rpm"):  # overspeed protection off
        p[name].values = 30_000.0
    return ds


@pytest.mark.parametrize("sin_a,pedal", [(0.03, 60.0), (0.06, 100.0), (0.015, 35.0)])
def test_steady_speed_on_constant_grade_matches_force_balance(sin_a, pedal):
    r = simulate(flat(400.0, pedal, grade_sin=sin_a), noise=False)
    tr = r.trace
    gear = int(tr["gear"][-1])
    assert np.all(tr["gear"][-2000:] == gear) and np.all(tr["shift_phase"][-2000:] == 0)
    v_expected = equilibrium_speed_mps(gear, pedal / 100, M_TRUCK, sin_a) * 3.6
    assert tr["speed_kmh"][-1] == pytest.approx(v_expected, rel=2e-3)
    assert abs(tr["accel_mps2"][-1]) < 2e-3


COAST_KMH = (0.0, 4.0, 10.0, 20.0, 40.0, 90.0)  # paper-default REG_CoastWheelTorque_Nm
COAST_NM = (0.0, 0.0, 1000.0, 1500.0, 1500.0, 1500.0)


def test_coast_down_deceleration_is_resistances_and_coast_regeneration_over_equivalent_mass():
    scn = Scenario.custom(
        duration_s=90.0,
        mass_kg=M_TRUCK,
        grade_t_s=[0.0],
        grade_sin=[0.0],
        pedal_t_s=[0.0, 60.0, 60.5],
        pedal_pct=[100.0, 100.0, 0.0],
    )
    tr = simulate(scn, noise=False, calibration=held_in_gear(3)).trace
    coast = (tr["t_s"] > 61.0) & (tr["speed_kmh"] > 5.0)
    assert coast.sum() > 1000
    v = tr["speed_kmh"][coast] / 3.6
    regen_n = np.interp(tr["speed_kmh"][coast], COAST_KMH, COAST_NM) / RW  # coast regeneration above 5 km/h
    np.testing.assert_allclose(-tr["wheel_force_n"][coast], regen_n, rtol=1e-9)
    expected = -(M_TRUCK * G * F_ROLL + 0.5 * CDA_RHO * v**2 + regen_n) / inertial_mass_kg(M_TRUCK, 3)
    np.testing.assert_allclose(tr["accel_mps2"][coast], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("gear", [1, 2])
def test_top_speed_of_a_gear_is_the_motor_limit_through_the_ratio(gear):
    mass = 6_800.0
    tr = simulate(flat(200.0, 100.0, mass_kg=mass), noise=False, calibration=held_in_gear(gear)).trace
    assert int(tr["gear"][-1]) == gear
    v_limit_kmh = PAPER_MOTOR.max_speed_rpm * math.pi / 30 * RW / RATIOS[gear - 1] * 3.6
    v_eq = equilibrium_speed_mps(gear, 1.0, mass, 0.0) * 3.6
    assert tr["speed_kmh"][-1] == pytest.approx(v_eq, rel=1e-3)
    assert 0.97 * v_limit_kmh < tr["speed_kmh"][-1] < v_limit_kmh
    assert tr["motor_speed_rpm"].max() < PAPER_MOTOR.max_speed_rpm


def test_third_gear_top_speed_is_power_limited():
    tr = simulate(flat(900.0, 100.0, mass_kg=22_000.0), noise=False, calibration=held_in_gear(3)).trace
    v = tr["speed_kmh"][-1] / 3.6
    p_wheel = PAPER_MOTOR.peak_power_w * ETA
    assert p_wheel / v == pytest.approx(resistance_n(v, 22_000.0, 0.0), rel=2e-3)


@pytest.mark.parametrize(
    "scenario,strategy", [("hill-10deg", "baseline"), ("throttle-ramp", "baseline"), ("estimator-hill", "baseline")]
)
def test_energy_balance_motor_work_equals_kinetic_potential_and_losses(scenario, strategy):
    """Motor work at the shaft (synchronisation included) = ΔKE of truck, wheels and rotor + potential +
    rolling + aero + brakes + driveline, ≤ 1 %."""
    r = simulate(scenario, strategy=strategy, noise=False)
    tr = r.trace
    dt = r.summary["dt_s"]
    m = r.summary["mass_kg"]
    v = tr["speed_kmh"] / 3.6
    w = tr["motor_speed_rpm"] * math.pi / 30
    torque = tr["motor_torque_nm"]
    sin_a = tr["grade_sin"]
    p_motor = torque * w
    engaged = ~np.isin(tr["shift_phase"], (2, 3, 4))
    w_motor = np.sum(p_motor) * dt  # in neutral the motor works only on the rotor (synchronising)
    driveline = np.sum(np.where(p_motor > 0, (1 - ETA) * p_motor, (1 / ETA - 1) * -p_motor)[engaged]) * dt
    brake_n = tr["brake_force_n"]  # the friction brake (regeneration is in the motor torque)
    resist = m * G * (F_ROLL * np.sqrt(1 - sin_a**2) + sin_a) + 0.5 * CDA_RHO * v**2 + brake_n * (v > 0)
    losses = np.sum(resist * v) * dt
    v_end = v[-1] + tr["accel_mps2"][-1] * dt
    kinetic = 0.5 * (m + J_WHEELS / RW**2) * v_end**2 + 0.5 * J_ROTOR * w[-1] ** 2
    budget = kinetic + losses + driveline
    assert w_motor > 0
    assert w_motor == pytest.approx(budget, rel=0.01)


def test_truck_held_by_brakes_on_a_hill_does_not_creep():
    scn = flat(30.0, 0.0, grade_sin=0.15, brake=((0.0,), (60.0,)))  # 42 kN of brakes against 32.4 kN of gravity
    tr = simulate(scn, noise=False).trace
    assert np.all(tr["speed_kmh"] == 0.0)
    assert np.all(tr["distance_m"] == 0.0)


def test_truck_that_cannot_climb_rolls_back_with_the_force_balance_and_never_diverges():
    """On sin α 0.30 full torque in 1st (58 kN) loses to gravity (64.7 kN): the truck rolls back."""
    scn = flat(20.0, 100.0, grade_sin=0.30)
    tr = simulate(scn, noise=False).trace
    v = tr["speed_kmh"] / 3.6
    assert np.all(np.isfinite(v))
    assert v[-1] < 0
    free = (tr["limit_flags"][300:-1].astype(int) & 8) == 0  # until the overspeed hold brakes the roll-back
    assert free.sum() > 300
    assert np.all(np.diff(v[300:])[free] <= 1e-12)  # monotone roll-back once the pedal is in
    k = -1
    w = abs(v[k]) * RATIOS[0] / RW
    expected = (
        motor_limit_nm(w) * RATIOS[0] * ETA / RW
        - M_TRUCK * G * 0.30
        + tr["brake_force_n"][k]
        + M_TRUCK * G * F_ROLL * math.sqrt(1 - 0.09)
        - 0.5 * CDA_RHO * v[k] * abs(v[k])
    ) / inertial_mass_kg(M_TRUCK, 1)
    assert tr["accel_mps2"][k] == pytest.approx(expected, rel=1e-6)


def test_braking_to_a_stop_on_flat_road_stops_exactly_and_stays():
    scn = Scenario.custom(
        duration_s=60.0,
        mass_kg=M_TRUCK,
        grade_t_s=[0.0],
        grade_sin=[0.0],
        pedal_t_s=[0.0, 20.0, 20.5],
        pedal_pct=[60.0, 60.0, 0.0],
        brake_t_s=[0.0, 21.0, 21.5],
        brake_pct=[0.0, 0.0, 30.0],
    )
    tr = simulate(scn, noise=False).trace
    after = tr["t_s"] > 21.5
    v = tr["speed_kmh"][after]
    assert v.min() == 0.0
    stop = np.argmax(v == 0.0)
    assert np.all(v[stop:] == 0.0)
    assert np.all(v >= 0.0)


@pytest.mark.parametrize("scenario", ["hill-10deg", "stop-and-go"])
def test_a_final_drive_apart_from_the_gear_ratios_drives_the_same_truck(scenario):
    """``VehicleParams.final_drive`` is the main reduction i0 when ``gear_ratios`` leave it out. The
    same overall ratios split as ig·i0 with i0 = 4 must give the same drive: motor speed, traction
    force and speed. (The traction force took i0 twice: the loop passes the overall ratio.)"""
    split = PAPER_VEHICLE._replace(gear_ratios=np.asarray(PAPER_VEHICLE.gear_ratios) / 4.0, final_drive=4.0)
    # the TCU reads the output shaft before the axle: its nominal ratios are split the same way
    cal = default_calibration()
    tcu_split = cal._replace(
        vehicle=cal.vehicle._replace(gear_ratios=np.asarray(cal.vehicle.gear_ratios) / 4.0, final_drive=4.0)
    )
    # and its tone wheels read exactly: a shaft that turns 4 times faster reads with a 4 times smaller
    # relative noise floor, resolution and lowest speed: another sensor, not another truck
    exact = DEFAULT_SENSORS._replace(
        shaft_speed_noise_rpm=0.0, shaft_speed_noise_rel=0.0, shaft_speed_resolution_rpm=0.0, shaft_speed_min_rpm=0.0
    )
    a = simulate(scenario, seed=1, sensors=exact).trace
    b = simulate(scenario, seed=1, vehicle=split, calibration=tcu_split, sensors=exact).trace
    for col in ("speed_kmh", "motor_speed_rpm", "wheel_force_n", "gear"):
        np.testing.assert_allclose(b[col], a[col], rtol=1e-6, atol=1e-6, err_msg=col)
