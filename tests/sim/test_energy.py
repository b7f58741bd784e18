"""Energy and limits in the plant: the balance battery → wheel → road on every built-in scenario, the loss
model and its maps, the battery, regeneration, the thermal torque limit, synchronisation power and the
overspeed protection. Expected values are computed here from the trace, Table 1 and the documented
parameters, not from the simulator's energy terms."""

import math

import numpy as np
import pytest

from backend.sim import Scenario, list_scenarios, simulate
from backend.sim.battery import PAPER_BATTERY
from backend.tcu.calibration import from_dataset
from backend.tcu.defaults import paper_default_dataset
from backend.tcu.schedule import guard_gear, overspeed_from_dataset
from backend.truck.efficiency import (
    EFF_SPEED_RPM,
    EFF_TORQUE_NM,
    PAPER_LOSS_MODEL,
    efficiency_maps,
    loss_grid_w,
    losses_w,
    spin_losses_w,
)
from backend.truck.motor import PAPER_MOTOR, max_torque_nm

G = 9.81
RW = 0.512
RATIOS = (55.75, 32.7, 13.68)
ETA = 0.92
F_ROLL = 0.0041
CDA_RHO = 0.56 * 7.92 * 1.225
J_ROTOR = 0.35
J_WHEELS = 100.0
R_BAT = 0.08
Q_AH = 300.0
NEUTRAL = (2, 3, 4)


def balance(r):
    """Energy from the cells and its uses, each computed from the trace (J)."""
    tr = r.trace
    dt = r.summary["dt_s"]
    v = tr["speed_kmh"] / 3.6
    a = tr["accel_mps2"]
    v_mid = v + 0.5 * a * dt
    m = tr["mass_kg"]
    sin_a = tr["grade_sin"]
    torque = tr["motor_torque_nm"]
    phase = tr["shift_phase"]
    gear = tr["gear"].astype(int)
    ratio = np.array(RATIOS)[gear - 1]
    in_gear = ~np.isin(phase, NEUTRAL)
    # shaft power: in gear at the mid-step speed; synchronising, on the rotor (recorded after the step)
    w_rec = tr["motor_speed_rpm"] * math.pi / 30
    w_mid = np.where(in_gear, v_mid * ratio / RW, w_rec - 0.5 * torque * dt / J_ROTOR)
    p_shaft = torque * w_mid
    driveline = np.where(in_gear, np.where(torque >= 0, (1 - ETA) * p_shaft, (1 / ETA - 1) * -p_shaft), 0.0)
    i = tr["battery_current_a"]
    uses = {
        "store": float(np.sum(tr["battery_power_w"] + R_BAT * i * i) * dt),
        "battery": float(np.sum(R_BAT * i * i) * dt),
        "motor+inverter": float(np.sum(tr["motor_loss_w"] + tr["inverter_loss_w"]) * dt),
        "driveline": float(np.sum(driveline) * dt),
        "aero": float(np.sum(0.5 * CDA_RHO * v * np.abs(v) * v_mid) * dt),
        "rolling": float(np.sum(m * G * F_ROLL * np.sqrt(1 - sin_a**2) * np.abs(v_mid)) * dt),
        "grade": float(np.sum(m * G * sin_a * v_mid) * dt),
        "friction_brake": float(np.sum(tr["brake_force_n"] * np.abs(v_mid)) * dt),
    }
    v_end = v[-1] + a[-1] * dt
    w_end = v_end * ratio[-1] / RW if in_gear[-1] else w_rec[-1]
    uses["kinetic"] = 0.5 * (m[-1] + J_WHEELS / RW**2) * v_end**2 + 0.5 * J_ROTOR * w_end**2
    return uses


@pytest.mark.parametrize("scenario", [s.id for s in list_scenarios()])
def test_energy_balance_battery_to_wheel_to_road_closes_within_half_a_percent(scenario):
    r = simulate(scenario, strategy="adaptive", seed=1)
    u = balance(r)
    spent = sum(v for k, v in u.items() if k != "store")
    scale = sum(abs(v) for k, v in u.items() if k != "store")  # descents: the store gains, the road gives
    assert abs(u["store"] - spent) <= 0.005 * scale, u
    # the run's own accounting agrees with this one and adds up to the battery energy
    m = r.metrics
    bd = m["energy_breakdown_kwh"]
    assert sum(bd.values()) == pytest.approx(m["battery_energy_kwh"], rel=1e-3, abs=2e-4)
    assert m["battery_energy_kwh"] * 3.6e6 == pytest.approx(u["store"], rel=0.005, abs=0.005 * scale)
    assert bd["aero"] * 3.6e6 == pytest.approx(u["aero"], rel=0.005, abs=2e3)
    assert bd["friction_brake"] * 3.6e6 == pytest.approx(u["friction_brake"], rel=0.005, abs=2e3)
    if m["distance_m"] > 100:
        assert m["kwh_per_100km"] == pytest.approx(m["battery_energy_kwh"] / (m["distance_m"] / 1e5), rel=2e-3)


def test_loss_model_peak_efficiency_and_shape():
    """Motor + inverter within the envelope: 94–96.5 % at best, falling at low torque and at low speed."""
    eta_m, eta_i = efficiency_maps()
    total = eta_m * eta_i
    s, t = np.meshgrid(EFF_SPEED_RPM, EFF_TORQUE_NM)
    env = np.abs(t) <= np.vectorize(lambda rpm: max_torque_nm(PAPER_MOTOR, rpm * math.pi / 30))(s) + 1e-9
    motoring = env & (t > 0)
    assert 0.94 <= total[motoring].max() <= 0.965
    assert 0.94 <= total[env & (t < 0)].max() <= 0.965  # generating: the same machine
    at = {(tt, ss): total[i, j] for i, tt in enumerate(EFF_TORQUE_NM) for j, ss in enumerate(EFF_SPEED_RPM)}
    assert at[(10.0, 6000.0)] < at[(100.0, 6000.0)] - 0.15  # low torque: spin losses dominate
    assert at[(300.0, 250.0)] < at[(300.0, 4000.0)] - 0.2  # low speed: copper losses dominate
    # copper ∝ T²: at standstill the loss quadruples with twice the torque (plus the inverter's ∝ I part)
    m1, _ = losses_w(PAPER_LOSS_MODEL, 0.0, 200.0)
    m2, _ = losses_w(PAPER_LOSS_MODEL, 0.0, 400.0)
    assert m2 == pytest.approx(4 * m1, rel=1e-9)


def test_efficiency_maps_and_spin_losses_give_back_the_loss_model():
    eta_m, eta_i = efficiency_maps()
    spin_m, spin_i = spin_losses_w()
    s_axis, t_axis, lm, li = loss_grid_w(EFF_SPEED_RPM, EFF_TORQUE_NM, eta_m, eta_i, spin_m, spin_i)
    assert s_axis[0] == 0.0 and 0.0 in t_axis
    ss, tt = np.meshgrid(s_axis[1:], t_axis)
    want_m, want_i = losses_w(PAPER_LOSS_MODEL, ss, tt)
    np.testing.assert_allclose(lm[:, 1:], want_m, rtol=1e-9)
    np.testing.assert_allclose(li[:, 1:], want_i, rtol=1e-9, atol=1e-9)


def test_trace_losses_follow_the_loss_model_and_the_battery_its_circuit():
    r = simulate("stop-and-go", seed=0)
    tr = r.trace
    dt = r.summary["dt_s"]
    loaded = (np.abs(tr["motor_torque_nm"]) > 60) & (tr["motor_speed_rpm"] > 1000) & (tr["shift_phase"] == 0)
    assert loaded.sum() > 1000
    want_m, want_i = losses_w(PAPER_LOSS_MODEL, tr["motor_speed_rpm"][loaded], tr["motor_torque_nm"][loaded])
    np.testing.assert_allclose(tr["motor_loss_w"][loaded], want_m, rtol=0.05)  # bilinear map vs model
    np.testing.assert_allclose(tr["inverter_loss_w"][loaded], want_i, rtol=0.05)
    # P = V_oc(SOC)·I − R·I², and the SOC integrates the current
    soc_before = np.concatenate([[PAPER_BATTERY.soc_init], tr["soc"][:-1]])
    v_oc = np.interp(soc_before, PAPER_BATTERY.soc_axis, PAPER_BATTERY.ocv_v)
    i = tr["battery_current_a"]
    np.testing.assert_allclose(tr["battery_power_w"], v_oc * i - R_BAT * i * i, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(np.diff(tr["soc"]), -i[1:] * dt / (3600 * Q_AH), rtol=1e-9, atol=1e-15)
    assert tr["soc"][-1] < PAPER_BATTERY.soc_init
    assert np.all(i <= PAPER_BATTERY.max_discharge_a) and np.all(i >= -PAPER_BATTERY.max_charge_a)


def test_no_regeneration_in_neutral_and_braking_is_regeneration_first():
    tr = simulate("throttle-ramp", noise=False).trace
    neutral = np.isin(tr["shift_phase"], NEUTRAL)
    assert neutral.sum() > 50
    assert np.all(tr["regen_force_n"][neutral] == 0.0) and np.all(tr["wheel_force_n"][neutral] == 0.0)
    demand = tr["brake_pct"] / 100 * 36_000 / RW
    coast = np.interp(tr["speed_kmh"], (0.0, 4.0, 10.0, 20.0, 40.0, 90.0), (0, 0, 1000, 1500, 1500, 1500)) / RW
    blended = (demand > 0) & (tr["shift_phase"] == 0) & (tr["speed_kmh"] > 5.0)
    covered = blended & ((tr["limit_flags"].astype(int) & 32) == 0)
    assert covered.sum() > 500
    # within the motor's limits the motor brakes alone: coast curve plus the whole demand
    assert np.all(tr["brake_force_n"][covered] == 0.0)
    np.testing.assert_allclose(tr["regen_force_n"][covered], coast[covered] + demand[covered], rtol=1e-9)
    # with the pedal released regeneration charges the battery
    assert tr["battery_power_w"][covered].max() < 0
    slow = (demand > 0) & (tr["speed_kmh"] > 0) & (tr["speed_kmh"] < 2.0)
    assert slow.sum() > 5 and np.all(tr["regen_force_n"][slow] == 0.0)  # faded out: the friction brake stops


def test_descent_recovers_energy_and_the_battery_charge_limit_holds():
    r = simulate("downhill-40kmh", noise=False)
    tr = r.trace
    m = r.metrics
    assert m["regen_recovered_kwh"] > 0.3 * (-r.energy_j["potential_j"] / 3.6e6)
    descent = (tr["grade_sin"] < -0.06) & (tr["shift_phase"] == 0) & (tr["speed_kmh"] > 30)
    assert np.all(tr["battery_power_w"][descent] < 0)
    # what the motor and battery cannot take, the friction brake does (the truck holds its speed)
    assert abs(tr["speed_kmh"][descent] - 40.0).max() < 4.0
    full = PAPER_BATTERY._replace(soc_init=0.97)
    r_full = simulate("downhill-40kmh", noise=False, battery=full)
    tr_full = r_full.trace
    soc_before = np.concatenate([[0.97], tr_full["soc"][:-1]])
    limit = np.interp(soc_before, PAPER_BATTERY.power_soc_axis, PAPER_BATTERY.max_charge_power_w)
    assert np.all(-tr_full["battery_power_w"] <= limit * 1.01 + 100.0)  # (the cap is set at the step's start speed)
    assert r_full.metrics["regen_recovered_kwh"] < 0.5 * m["regen_recovered_kwh"]
    assert r_full.energy_j["brake_j"] > r.energy_j["brake_j"]
    assert (tr_full["limit_flags"].astype(int) & 4).any()


def test_peak_torque_lasts_the_calibrated_time_then_falls_to_rated_and_recovers():
    """Full pedal against the brakes at standstill: 580 Nm for 60 s, then down to the rated 350 Nm."""
    scn = Scenario.custom(
        duration_s=400.0,
        mass_kg=22_000.0,
        grade_t_s=[0.0],
        grade_sin=[0.0],
        pedal_t_s=[0.0, 0.5, 150.0, 150.1],
        pedal_pct=[100.0, 100.0, 100.0, 0.0],
        brake_t_s=[0.0],
        brake_pct=[100.0],
    )
    tr = simulate(scn, noise=False).trace
    t = tr["t_s"]
    assert np.all(tr["speed_kmh"] == 0.0)
    torque = tr["motor_torque_nm"]
    assert np.all(torque[(t >= 0.5) & (t < 59.9)] == pytest.approx(580.0))
    assert torque[np.searchsorted(t, 60.5)] < 580.0
    assert torque[(t > 120) & (t < 150)] == pytest.approx(350.0)
    assert np.all(torque[(t > 60) & (t < 150)] >= 350.0 - 1e-9)
    # the I²t state: θ' = ((T/350)² − θ)/300 s, from cold
    theta = tr["motor_thermal"]
    assert theta[np.searchsorted(t, 30.0)] == pytest.approx((580 / 350) ** 2 * (1 - math.exp(-30.01 / 300)), rel=1e-3)
    # after the pedal is released the motor cools and the peak comes back
    assert tr["motor_torque_limit_nm"][-1] == pytest.approx(580.0)
    assert ((tr["limit_flags"].astype(int) & 1) > 0)[(t > 61) & (t < 150)].all()


def test_synchronisation_stays_within_the_power_envelope():
    tr = simulate("throttle-ramp", noise=False).trace
    sync = tr["shift_phase"] == 4
    assert sync.sum() > 10
    w = tr["motor_speed_rpm"][sync] * math.pi / 30
    p = np.abs(tr["motor_torque_nm"][sync] * w)
    assert p.max() <= PAPER_MOTOR.peak_power_w * 1.01
    assert np.abs(tr["motor_torque_nm"][sync]).max() <= 580.0 + 1e-9
    assert ((tr["limit_flags"][sync].astype(int) & 16) > 0).any()  # the 2→3 at 8,800 rpm is power-limited


def _descent(sin_a=-0.139):
    """22 t on −8°: pedal 30 % for 10 s, then released (the issue's runaway case)."""
    return Scenario.custom(
        duration_s=120.0,
        mass_kg=22_000.0,
        grade_t_s=[0.0],
        grade_sin=[sin_a],
        pedal_t_s=[0.0, 1.0, 10.0, 10.5],
        pedal_pct=[0.0, 30.0, 30.0, 0.0],
    )


@pytest.mark.parametrize("strategy", ["baseline", "adaptive"])
def test_overspeed_protection_holds_the_motor_below_its_limit_on_a_steep_descent(strategy):
    r = simulate(_descent(), strategy=strategy)
    tr = r.trace
    assert r.metrics["overspeed_s"] == 0.0
    assert tr["motor_speed_rpm"].max() < PAPER_MOTOR.max_speed_rpm
    assert r.metrics["overspeed_hold_s"] > 10.0
    assert tr["speed_kmh"].max() < 175.0
    # without the protection the same drive overspeeds the motor
    ds = paper_default_dataset()
    for name in ("OVS_Upshift_rpm", "OVS_Hold_rpm", "OVS_DownshiftMax_rpm"):
        ds.parameters[name].values = 30_000.0
    off = simulate(_descent(), strategy=strategy, calibration=ds)
    assert off.metrics["overspeed_s"] > 10.0


def test_no_downshift_that_would_overspeed_the_motor():
    """A schedule that asks for 2nd below 110 km/h: the guard lets the 3→2 happen only where 2nd is safe."""
    ds = paper_default_dataset()
    n = len(ds.parameters["SHFT_Dn32_kmh"].values)
    ds.parameters["SHFT_Dn32_kmh"].values = [110.0] * n
    scn = Scenario.custom(
        duration_s=300.0,
        mass_kg=6_800.0,
        grade_t_s=[0.0],
        grade_sin=[0.0],
        pedal_t_s=[0.0, 2.0],
        pedal_pct=[0.0, 100.0],
    )
    r = simulate(scn, calibration=ds, noise=False)
    rpm_per_kmh_2nd = RATIOS[1] / RW / 3.6 * 30 / math.pi
    downs = [s for s in r.shifts if (s.from_gear, s.to_gear) == (3, 2)]
    assert all(s.speed_kmh * rpm_per_kmh_2nd <= 10_500 * 1.01 for s in downs)
    assert r.trace["speed_kmh"].max() > 80.0 and r.trace["gear"][-1] == 3
    assert r.metrics["overspeed_s"] == 0.0
    guard = overspeed_from_dataset(paper_default_dataset())
    rpk = np.array([g / RW / 3.6 * 30 / math.pi for g in RATIOS])
    assert guard_gear(guard, 3, 2, rpk, 90.0) == 3  # 15,250 rpm in 2nd: refused
    assert guard_gear(guard, 3, 2, rpk, 40.0) == 2
    assert guard_gear(guard, 1, 1, rpk, 40.0) == 2  # 11,550 rpm in 1st: forced upshift


def test_battery_discharge_limit_cuts_the_drive_torque_near_empty():
    low = PAPER_BATTERY._replace(soc_init=0.07)
    r = simulate("estimator-flat", noise=False, battery=low)
    tr = r.trace
    soc_before = np.concatenate([[0.07], tr["soc"][:-1]])
    limit = np.interp(soc_before, PAPER_BATTERY.power_soc_axis, PAPER_BATTERY.max_discharge_power_w)
    assert np.all(tr["battery_power_w"] <= limit * 1.01 + 100.0)  # (the cap is set at the step's start speed)
    assert (tr["limit_flags"].astype(int) & 2).any()
    normal = simulate("estimator-flat", noise=False)
    assert r.metrics["distance_m"] < normal.metrics["distance_m"]


def test_calibrated_maps_drive_the_plant():
    """A worse inverter map in the dataset costs battery energy on the same drive; shaft work is unchanged."""
    ds = paper_default_dataset()
    p = ds.parameters["MOT_EffInverter"]
    p.values = [[max(0.05, v - 0.05) for v in row] for row in p.values]
    cal = from_dataset(ds)
    base = simulate("estimator-flat", noise=False)
    worse = simulate("estimator-flat", noise=False, calibration=cal)
    assert worse.metrics["energy_traction_kwh"] == pytest.approx(base.metrics["energy_traction_kwh"], rel=1e-6)
    assert worse.metrics["battery_energy_kwh"] > base.metrics["battery_energy_kwh"] * 1.03
    with pytest.raises(ValueError, match="MOT_EffInverter"):
        bad = paper_default_dataset()
        bad.parameters["MOT_EffInverter"].values = bad.parameters["MOT_EffInverter"].values[:-1]
        from_dataset(bad)
