"""The simulation loop: plant, sensors and driver, with the TCU in the loop.

One numba-compiled loop.  Each step: the sensors read the plant, the driver works the pedals, the TCU
(``backend.tcu.controller.tcu_step``: estimators, shift points, adaptive offset, shift decision, overspeed
guard and hold, the AMT's shift execution) turns the signals into a command, and the plant (``vehicle``,
``motor``, the drive's losses and thermal limit of ``backend.truck.powertrain``, ``battery``) acts on it.
There is one implementation of each model, readable per concept, compiled once (cached on disk) and run
without Python overhead per step.  The plant reads no TCU calibration: ``run`` hands the converted
calibration's ``powertrain`` (the drive's data) to the plant and the rest to the controller.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from backend.sim.battery import current_a, power_limits_w
from backend.sim.driver import DRIVER_STATE_SIZE, driver_step
from backend.sim.road import grade_at_position
from backend.tcu.controller import (
    N_PUBLISHED,
    P_DN,
    P_GRADE,
    P_GRADE_LEVEL,
    P_GRADE_MODEL,
    P_GRADE_STD,
    P_GRADE_TABLE,
    P_GRADE_VALID,
    P_MASS,
    P_MASS_CONVERGED,
    P_MASS_LEVEL,
    P_MASS_STD,
    P_MASS_VALID,
    P_OFFSET,
    P_REFUTED_BY,
    P_UP,
    REFUTED_BY_ROAD,
    REFUTED_BY_TEST,
    TCU_STATE_SIZE,
    tcu_init,
    tcu_step,
)
from backend.tcu.measurement import TcuSignals
from backend.tcu.shift_execution import SYNC, phase_in_neutral
from backend.truck.motor import RPM_PER_RADPS, max_torque_nm
from backend.truck.powertrain import (
    coast_wheel_torque_nm,
    drive_losses_w,
    regen_fade,
    thermal_budget,
    thermal_limit_nm,
    thermal_step,
)
from backend.truck.sensors import (
    N_ACCEL,
    N_ACCEL_DRIFT,
    N_INPUT_SPEED,
    N_OUTPUT_SPEED,
    NOISE_CHANNELS,
    accel_reading_mps2,
    quantize,
    shaft_speed_reading_rpm,
    shaft_window_steps,
)
from backend.truck.vehicle import G_MPS2, aero_force_n, equivalent_mass_kg, step_speed, wheel_force_n

COLUMNS = (
    "t_s",
    "speed_kmh",
    "accel_mps2",
    "pedal_pct",
    "brake_pct",
    "gear",
    "target_gear",
    "shift_phase",
    "motor_speed_rpm",
    "motor_torque_nm",
    "grade_sin",
    "mass_kg",
    "lever_push_mm",
    "lever_select_mm",
    "valve_push_ma",
    "valve_select_ma",
    "distance_m",
    "wheel_force_n",
    "speed_meas_kmh",
    "torque_meas_nm",
    "mass_est_kg",
    "grade_sin_est",
    "grade_sin_est_table",
    "grade_sin_est_model",
    "mass_level",
    "grade_level",
    "shift_offset_kmh",
    "upshift_point_kmh",
    "downshift_point_kmh",
    "mass_converged",
    "brake_force_n",
    # ---- issue 11: drive and battery ----
    "regen_force_n",
    "motor_loss_w",
    "inverter_loss_w",
    "battery_power_w",
    "battery_current_a",
    "soc",
    "motor_torque_limit_nm",
    "motor_thermal",
    "limit_flags",
    # ---- issue 10: what the estimators know ----
    "brake_pressure_bar",
    "mass_est_valid",
    "grade_sin_est_valid",
    "grade_sin_est_std",
    "mass_est_std_kg",
    "mass_refuted_by",
    # ---- issue 30: the shaft speeds and the accelerometer as the TCU reads them ----
    "input_speed_meas_rpm",
    "output_speed_meas_rpm",
    "accel_meas_mps2",
)
"""Trace columns. ``brake_force_n``: the friction brake's force; ``regen_force_n``: the braking force the
motor gives at the wheels (coast regeneration, blended braking, overspeed hold); ``battery_power_w``: at the
pack terminals (> 0 discharging); ``motor_thermal``: the normalised winding temperature θ;
``limit_flags``: a bit set of the limits acting (see ``LIMIT_FLAGS``). ``mass_est_std_kg`` and
``grade_sin_est_std``: 1σ of the published estimates (NaN while they are not known). ``mass_refuted_by``: at
the step a test refuted the published mass, which (``REFUTED_BY_TEST``, ``REFUTED_BY_ROAD``), else 0.
``input_speed_meas_rpm``, ``output_speed_meas_rpm``, ``accel_meas_mps2``: the gearbox's shaft speeds and the
TCU's accelerometer as the TCU read them at the start of the step (``backend.truck.sensors``; the
accelerometer NaN on a truck without one)."""
__all__ = ["COLUMNS", "ENERGY_TERMS", "LIMIT_FLAGS", "REFUTED_BY_ROAD", "REFUTED_BY_TEST", "run"]
COL = {name: i for i, name in enumerate(COLUMNS)}
(
    C_T,
    C_V,
    C_A,
    C_PED,
    C_BRK,
    C_GEAR,
    C_TGT,
    C_PHASE,
    C_WM,
    C_TM,
    C_GRADE,
    C_MASS,
    C_PUSH,
    C_SEL,
    C_VPUSH,
    C_VSEL,
    C_X,
    C_FT,
    C_VMEAS,
    C_TMEAS,
    C_MEST,
    C_GEST,
    C_GEST_T,
    C_GEST_M,
    C_MLVL,
    C_GLVL,
    C_OFF,
    C_UP,
    C_DN,
    C_MCONV,
    C_FBRK,
    C_FREG,
    C_LMOT,
    C_LINV,
    C_PBAT,
    C_IBAT,
    C_SOC,
    C_TLIM,
    C_THETA,
    C_FLAGS,
    C_PRESS,
    C_MVALID,
    C_GVALID,
    C_GSTD,
    C_MSTD,
    C_REFBY,
    C_NIN,
    C_NOUT,
    C_AMEAS,
) = range(len(COLUMNS))

LIMIT_FLAGS = {
    "thermal_derate": 1,
    "battery_discharge": 2,
    "battery_charge": 4,
    "overspeed_hold": 8,
    "sync_power": 16,
    "regen_short": 32,
}
"""Bits of ``limit_flags``: the motor's thermal limit below peak torque; drive torque cut by the battery's
discharge limit; regeneration cut by its charge limit; the TCU's overspeed hold braking; synchronisation
held to the power envelope; a brake demand regeneration could not cover (the friction brake gives more)."""
F_THERMAL, F_BAT_DIS, F_BAT_CHG, F_HOLD, F_SYNC, F_REGEN_SHORT = 1, 2, 4, 8, 16, 32

ENERGY_TERMS = (
    "motor_traction_j",
    "motor_regen_j",
    "driveline_loss_j",
    "rolling_j",
    "aero_j",
    "brake_j",
    "potential_j",
    "kinetic_j",
    "rotor_j",
    "engage_j",
    "motor_loss_j",
    "inverter_loss_j",
    "battery_loss_j",
    "battery_terminal_j",
    "battery_store_j",
    "battery_discharge_j",
    "battery_charge_j",
    "regen_brake_j",
)
"""Energy terms of a run, J. ``motor_traction_j`` / ``motor_regen_j``: shaft work driving (> 0) and
generating (< 0); ``kinetic_j``: the truck's translation and its wheels (m + J_wheels/rw²); ``rotor_j``: the
rotor's kinetic energy (coupled in gear, speed-controlled while synchronising); ``engage_j``: rotor energy
lost when the dog clutch meshes with the residual synchronisation error; ``battery_terminal_j``: net energy
out of the pack terminals; ``battery_store_j``: net energy taken from the cells (V_oc·I; terminal +
internal loss); ``battery_discharge_j`` / ``battery_charge_j``: the store's energy out (> 0) and back in
(< 0); ``regen_brake_j``: braking energy the motor took at the wheels (coast, blended braking, hold)."""
(
    W_TRAC,
    W_REGEN,
    W_DRIVELINE,
    W_ROLL,
    W_AERO,
    W_BRAKE,
    W_POT,
    W_KIN,
    W_ROTOR,
    W_ENGAGE,
    W_LMOT,
    W_LINV,
    W_LBAT,
    W_BTERM,
    W_BSTORE,
    W_BDIS,
    W_BCHG,
    W_REGBRK,
) = range(len(ENERGY_TERMS))


@njit(cache=True, error_model="numpy")
def _drive_cap_nm(pt, w, t_cap, p_dis):
    """Largest motoring torque ≤ ``t_cap`` whose electrical power stays within ``p_dis`` at speed ``w``."""
    rpm = w * RPM_PER_RADPS
    lm, li = drive_losses_w(pt, rpm, t_cap)
    if t_cap * w + lm + li <= p_dis:
        return t_cap
    t = t_cap
    for _ in range(4):  # fixed point on T = (P − losses(T)) / ω; the losses change slowly with T
        lm, li = drive_losses_w(pt, rpm, t)
        t = min(max((p_dis - lm - li) / max(w, 1e-6), 0.0), t_cap)
    return t


@njit(cache=True, error_model="numpy")
def _regen_cap_nm(pt, w, t_cap, p_chg):
    """Largest generating torque magnitude ≤ ``t_cap`` whose charging power stays within ``p_chg``."""
    rpm = w * RPM_PER_RADPS
    lm, li = drive_losses_w(pt, rpm, -t_cap)
    if t_cap * w - lm - li <= p_chg:
        return t_cap
    t = t_cap
    for _ in range(4):
        lm, li = drive_losses_w(pt, rpm, -t)
        t = min(max((p_chg + lm + li) / max(w, 1e-6), 0.0), t_cap)
    return t


def torque_delay_steps(sens, dt_s: float) -> tuple[int, float]:
    """The network delay of the torque signal as ``(n, f)``: the TCU reads at step ``k`` the motor's
    torque of ``(k − n − f)·dt``, between the torques of steps ``k − n`` and ``k − n − 1`` (linear
    interpolation: the network samples the motor's torque at its own instants, not the plant's steps).

    ``n ≥ 1`` (the TCU reads the network before the motor answers in the same step, so a delay below one
    step counts as one) and ``0 ≤ f < 1``; a delay on the step grid gives ``f = 0``.
    """
    steps = max(float(sens.torque_delay_s) / dt_s, 1.0)
    n = int(np.floor(steps + 1e-9))
    f = steps - n
    return n, (f if f > 1e-9 else 0.0)


def workspace_size(delay_steps: int, shaft_steps: int = 0) -> int:
    """Length of the loop's scratch array for a torque delay of ``delay_steps`` and shaft speeds whose window
    and delay span ``shaft_steps`` steps."""
    return TCU_STATE_SIZE + N_PUBLISHED + DRIVER_STATE_SIZE + 2 * (shaft_steps + 1) + delay_steps


def run(
    veh,
    mot,
    bat,
    sens,
    cal,
    adaptive_on,
    dt_s,
    grade_sin,
    mass_kg,
    pedal_pct,
    brake_pct,
    noise,
    out,
    energy,
    follow_on,
    drv,
    target_kmh,
    road_x_m=None,
    road_sin=None,
):
    """Simulate ``mass_kg.size`` steps; fill ``out[column, step]`` and ``energy[term]`` (see ``_loop``).

    The gradient is ``grade_sin`` per step (over time), or, with ``road_x_m`` and ``road_sin`` (a road over
    distance: breakpoints in m and sin α), read at the truck's position each step; ``grade_sin`` is then
    not used.

    Allocates the loop's state (``_loop`` runs without numba's reference-counting runtime, so it allocates
    nothing itself).
    """
    delay_n, delay_f = torque_delay_steps(sens, dt_s)
    delay = delay_n + (1 if delay_f > 0.0 else 0)  # torques kept: n, or n + 1 to interpolate
    shaft_delay, shaft_window = shaft_window_steps(sens, dt_s)
    if noise.shape[0] < NOISE_CHANNELS or noise.shape[1] < mass_kg.size:
        raise ValueError(f"noise: needs {NOISE_CHANNELS} rows of one sample per step (noise_samples)")
    _loop(
        veh,
        mot,
        bat,
        sens,
        cal,
        adaptive_on,
        dt_s,
        grade_sin,
        mass_kg,
        pedal_pct,
        brake_pct,
        noise,
        out,
        energy,
        follow_on,
        drv,
        target_kmh,
        np.empty(0) if road_x_m is None else np.ascontiguousarray(road_x_m, dtype=np.float64),
        np.empty(0) if road_sin is None else np.ascontiguousarray(road_sin, dtype=np.float64),
        delay,
        delay_f,
        shaft_delay,
        shaft_window,
        np.zeros(workspace_size(delay, shaft_delay + shaft_window)),
    )


# ``_nrt=False``: compiled without numba's runtime (NRT). With it, every array inside the calibration and
# plant tuples carries a reference count that each compiled call taking such a tuple raises and lowers
# with atomic instructions: measured with ``perf``, that was about 60 % of the loop's time. Without the
# runtime the arrays the loop gets from Python carry no count (Python keeps them alive for the call) and
# the functions it calls are compiled the same way; the price is that the loop and the TCU and plant
# functions it calls cannot allocate arrays (numba refuses to compile them if they do).
@njit(cache=True, error_model="numpy", _nrt=False)  # type: ignore[call-overload]  # _nrt: private numba option, not in its stubs
def _loop(
    veh,
    mot,
    bat,
    sens,
    cal,
    adaptive_on,
    dt_s,
    grade_sin,
    mass_kg,
    pedal_pct,
    brake_pct,
    noise,
    out,
    energy,
    follow_on,
    drv,
    target_kmh,
    road_x_m,
    road_sin,
    delay,
    delay_frac,
    shaft_delay,
    shaft_window,
    work,
):
    """Simulate ``mass_kg.size`` steps; fill ``out[column, step]`` and ``energy[term]``.

    The road's gradient: with ``road_x_m`` empty, ``grade_sin[k]`` at step ``k`` (a profile over time);
    else the profile ``(road_x_m, road_sin)`` over distance at the plant's true position ``x`` at the start
    of the step (it rolls back with the truck).

    ``mass_kg`` is the plant's true mass per step (a load change at a stop is a step in it);
    ``veh.mass_kg`` is not used by the loop. The TCU is not told the mass. ``bat`` is the traction
    battery (``backend.sim.battery.BatteryParams``).

    With ``follow_on`` the driver ``drv`` works pedal and brake towards ``target_kmh`` (the target
    speed ``drv.preview_s`` ahead, per step) from the measured speed; else ``pedal_pct`` and
    ``brake_pct`` are the driver's inputs.
    """
    n = mass_kg.size
    over_distance = road_x_m.size > 0
    if over_distance:
        if road_sin.size != road_x_m.size:
            raise ValueError("road_sin: needs one value per road_x_m breakpoint")
    elif grade_sin.size < n:
        raise ValueError("grade_sin: needs one value per step")
    road_i = 0
    # the TCU's state, what it publishes, the driver's state and the torque history, in ``work``
    # (zeros, ``workspace_size(delay)`` long)
    o_pub = TCU_STATE_SIZE
    o_drv = o_pub + N_PUBLISHED
    o_shaft = o_drv + DRIVER_STATE_SIZE
    n_ring = shaft_delay + shaft_window + 1
    o_hist = o_shaft + 2 * n_ring
    if work.size != o_hist + delay:
        raise ValueError("work: wrong size (see workspace_size)")
    # the shaft speeds of the last steps: the TCU reads the mean over a window ``shaft_window`` steps long
    # that ended ``shaft_delay`` steps ago
    n_in_ring = work[o_shaft : o_shaft + n_ring]
    n_out_ring = work[o_shaft + n_ring : o_hist]
    tcu = work[:o_pub]
    tcu_init(tcu, cal, dt_s)
    pub = work[o_pub:o_drv]
    drv_state = work[o_drv:o_shaft]
    # the torque read at step k was sent at step k - delay, or between two steps (``torque_delay_steps``)
    torque_hist = work[o_hist:]
    rw = veh.wheel_radius_m
    j_rotor = mot.inertia_kgm2
    # the drive's data (not the TCU's), taken out of the tuple once: an attribute of a tuple that holds
    # arrays, read in the loop, costs an atomic reference count per array and read (numba's runtime)
    pt = cal.powertrain
    gear_ratios = veh.gear_ratios
    v = 0.0
    x = 0.0
    motor_w = 0.0
    motor_torque = 0.0
    soc = bat.soc_init
    theta = 0.0
    theta_max = thermal_budget(pt, mot.peak_torque_nm)
    theta_decay = np.exp(-dt_s / pt.thermal_tau_s)
    energy[:] = 0.0
    friction_prev_n = 0.0
    brake_gain_real = sens.brake_gain_npbar * (1.0 + sens.brake_gain_error)
    brake_max_n = veh.max_brake_torque_nm / rw
    accel_bias = sens.accel_bias_mps2
    drift_step = sens.accel_drift_mps2_per_sqrt_s * np.sqrt(dt_s)
    acc_prev = 0.0
    for k in range(n):
        if over_distance:
            sin_a, road_i = grade_at_position(road_x_m, road_sin, x, road_i)
        else:
            sin_a = grade_sin[k]
        m = mass_kg[k]
        ped = pedal_pct[k]
        brk = brake_pct[k]
        flags = 0
        # ---- sensors (what the TCU sees) ----
        v_meas = quantize(v * 3.6 + sens.speed_noise_kmh * noise[0, k], sens.speed_resolution_kmh)
        if delay_frac > 0.0:
            # the torque of (k − n − f)·dt: between steps k − n and k − n − 1 (n = delay − 1)
            sent = (1.0 - delay_frac) * torque_hist[(k + 1) % delay] + delay_frac * torque_hist[k % delay]
        else:
            sent = torque_hist[k % delay]
        gain = 1.0 + sens.torque_gain_error + sens.torque_gain_per_theta * theta
        torque_meas = quantize(sent * gain + sens.torque_noise_nm * noise[1, k], sens.torque_resolution_nm)
        # the gearbox's shaft speeds (tone wheels) and the accelerometer in the TCU's housing
        n_in_ring[k % n_ring] = motor_w * RPM_PER_RADPS
        n_out_ring[k % n_ring] = v * veh.final_drive / rw * RPM_PER_RADPS
        i_end = (k - shaft_delay + n_ring) % n_ring
        i_start = (k - shaft_delay - shaft_window + 2 * n_ring) % n_ring
        n_in_true = 0.5 * (n_in_ring[i_end] + n_in_ring[i_start])
        n_out_true = 0.5 * (n_out_ring[i_end] + n_out_ring[i_start])
        n_in_meas = shaft_speed_reading_rpm(sens, n_in_true, noise[N_INPUT_SPEED, k])
        n_out_meas = shaft_speed_reading_rpm(sens, n_out_true, noise[N_OUTPUT_SPEED, k])
        accel_bias += drift_step * noise[N_ACCEL_DRIFT, k]
        accel_meas = accel_reading_mps2(sens, acc_prev, sin_a, v, accel_bias, noise[N_ACCEL, k])
        if follow_on:
            ped, brk = driver_step(drv_state, drv, target_kmh[k], v_meas, dt_s)
        # the brake system's pressure signal: the friction brake's force of the last step
        press = 0.0
        if brake_gain_real > 0.0:
            press = max(friction_prev_n / brake_gain_real + sens.brake_pressure_noise_bar * noise[2, k], 0.0)
        # ---- TCU ----
        sig = TcuSignals(v_meas, torque_meas, ped, brk, press, n_in_meas, n_out_meas, accel_meas)
        cmd = tcu_step(tcu, cal, adaptive_on, sig, dt_s, pub)
        hold_n = cmd.hold_force_n
        target_w = cmd.sync_speed_radps
        sync_rate = cmd.sync_rate_radps2
        factor = cmd.torque_factor
        phase_exec = cmd.shift_phase
        gear_now = cmd.gear
        ratio = gear_ratios[gear_now - 1] * veh.final_drive
        # ---- motor and plant ----
        brake_demand_n = min(brk / 100.0 * brake_max_n + hold_n, brake_max_n)
        if hold_n > 0.0:
            flags |= F_HOLD
        p_dis, p_chg = power_limits_w(bat, soc)
        t_lim = thermal_limit_nm(pt, theta, mot.peak_torque_nm, theta_max)
        if t_lim < mot.peak_torque_nm:
            flags |= F_THERMAL
        regen_n = 0.0
        if phase_in_neutral(phase_exec):
            # rotor decoupled: only the wheels' inertia adds to the mass; no regeneration
            traction = 0.0
            friction_n = brake_demand_n
            w_rec = motor_w
            if int(phase_exec) == SYNC:
                # speed-controlled to the target gear's speed, within the torque/power envelope
                rate = min(sync_rate, min(max_torque_nm(mot, motor_w), t_lim) / j_rotor)
                if rate < sync_rate:
                    flags |= F_SYNC
                dw = min(max(target_w - motor_w, -rate * dt_s), rate * dt_s)
                # ... and within the battery's charge and discharge limits
                t_sync = j_rotor * dw / dt_s
                w_abs = abs(motor_w)
                if t_sync * motor_w < 0.0:
                    t_ok = _regen_cap_nm(pt, w_abs, abs(t_sync), p_chg)
                    if t_ok < abs(t_sync):
                        flags |= F_BAT_CHG | F_SYNC
                        dw *= t_ok / abs(t_sync)
                elif t_sync * motor_w > 0.0:
                    t_ok = _drive_cap_nm(pt, w_abs, abs(t_sync), p_dis)
                    if t_ok < abs(t_sync):
                        flags |= F_BAT_DIS | F_SYNC
                        dw *= t_ok / abs(t_sync)
                motor_torque = j_rotor * dw / dt_s
                energy[W_ROTOR] += 0.5 * j_rotor * ((motor_w + dw) ** 2 - motor_w**2)
                p_motor = motor_torque * (motor_w + 0.5 * dw)
                w_loss = motor_w + 0.5 * dw
                motor_w += dw
                w_rec = motor_w
            else:
                motor_torque = 0.0
                p_motor = 0.0
                w_loss = motor_w
            v_new, acc = step_speed(veh, v, 0.0, friction_n, sin_a, dt_s, m, equivalent_mass_kg(veh, m, j_rotor, 0.0))
        else:
            # rotor coupled through the gear: δ·m = m + J_rotor·ratio²/rw² + J_wheels/rw²
            w_rec = v * ratio / rw
            w_loss = w_rec
            if motor_w != w_rec:  # the dog clutch meshed with the residual synchronisation error
                energy[W_ENGAGE] += 0.5 * j_rotor * (motor_w * motor_w - w_rec * w_rec)
            t_env = max_torque_nm(mot, w_rec)
            t_cap = min(t_env, t_lim)
            # driving: the pedal asks a share of the motor's envelope, within the thermal and the
            # battery's limit
            t_drive = min(ped / 100.0 * t_env, t_cap)
            if t_drive > 0.0:
                t_ok = _drive_cap_nm(pt, abs(w_rec), t_drive, p_dis)
                if t_ok < t_drive:
                    flags |= F_BAT_DIS
                    t_drive = t_ok
            # regeneration: coast curve with the pedal released, brake demand regeneration first
            fade = regen_fade(pt, v * 3.6)
            t_gen = 0.0
            if fade > 0.0 and v > 0.0 and (ped <= 0.0 or brake_demand_n > 0.0):
                t_gen = _regen_cap_nm(pt, abs(w_rec), t_cap, p_chg) * fade
                if t_gen < t_cap * fade:
                    flags |= F_BAT_CHG
            f_gen = t_gen * ratio / (veh.driveline_eff * rw)  # wheel force of the largest regen torque
            f_coast = coast_wheel_torque_nm(pt, v * 3.6) / rw * fade if ped <= 0.0 else 0.0
            f_coast = min(f_coast, f_gen)
            f_brake_regen = min(brake_demand_n * pt.blend_share * fade, f_gen - f_coast)
            if f_brake_regen < brake_demand_n and brake_demand_n > 0.0 and v > 0.0:
                flags |= F_REGEN_SHORT
            t_regen = (f_coast + f_brake_regen) * veh.driveline_eff * rw / ratio
            if v <= 0.0:  # no regeneration at standstill or rolling back
                t_regen = 0.0
                f_brake_regen = 0.0
            motor_torque = (t_drive - t_regen) * factor
            traction = wheel_force_n(veh, motor_torque, ratio)
            # the friction brake gives the brake demand the motor does not (also while torque ramps)
            friction_n = max(brake_demand_n - f_brake_regen * factor, 0.0)
            regen_n = -traction if traction < 0.0 else 0.0
            v_new, acc = step_speed(
                veh, v, traction, friction_n, sin_a, dt_s, m, equivalent_mass_kg(veh, m, j_rotor, ratio)
            )
            p_motor = motor_torque * 0.5 * (v + v_new) * ratio / rw
            energy[W_DRIVELINE] += (p_motor - traction * 0.5 * (v + v_new)) * dt_s
            if traction < 0.0:
                energy[W_REGBRK] += -traction * 0.5 * (v + v_new) * dt_s
            motor_w = v_new * ratio / rw
            energy[W_ROTOR] += 0.5 * j_rotor * (motor_w * motor_w - w_rec * w_rec)
        # ---- electrical side: motor and inverter losses, battery ----
        loss_m, loss_i = drive_losses_w(pt, w_loss * RPM_PER_RADPS, motor_torque)
        p_el = p_motor + loss_m + loss_i
        i_bat = current_a(bat, soc, p_el)
        loss_b = bat.resistance_ohm * i_bat * i_bat
        p_store = p_el + loss_b
        soc -= i_bat * dt_s / (3600.0 * bat.capacity_ah)
        theta = thermal_step(pt, theta, motor_torque, theta_decay)
        energy[W_LMOT] += loss_m * dt_s
        energy[W_LINV] += loss_i * dt_s
        energy[W_LBAT] += loss_b * dt_s
        energy[W_BTERM] += p_el * dt_s
        energy[W_BSTORE] += p_store * dt_s
        if p_store >= 0.0:
            energy[W_BDIS] += p_store * dt_s
        else:
            energy[W_BCHG] += p_store * dt_s
        # ---- energy at the road ----
        v_mid = 0.5 * (v + v_new)
        if p_motor >= 0.0:
            energy[W_TRAC] += p_motor * dt_s
        else:
            energy[W_REGEN] += p_motor * dt_s
        cos_a = np.sqrt(1.0 - sin_a * sin_a)
        energy[W_AERO] += aero_force_n(veh, v) * v_mid * dt_s
        energy[W_POT] += m * G_MPS2 * sin_a * v_mid * dt_s
        energy[W_KIN] += 0.5 * equivalent_mass_kg(veh, m, 0.0, 0.0) * (v_new * v_new - v * v)
        # rolling resistance and brakes (Coulomb forces) absorb their force times the distance
        energy[W_ROLL] += m * G_MPS2 * veh.roll_coeff * cos_a * abs(v_mid) * dt_s
        energy[W_BRAKE] += friction_n * abs(v_mid) * dt_s
        torque_hist[k % delay] = motor_torque
        friction_prev_n = friction_n
        # ---- record ----
        out[C_T, k] = k * dt_s
        out[C_V, k] = v * 3.6
        out[C_A, k] = acc
        out[C_PED, k] = ped
        out[C_BRK, k] = brk
        out[C_GEAR, k] = gear_now
        out[C_TGT, k] = cmd.target_gear
        out[C_PHASE, k] = phase_exec
        out[C_WM, k] = w_rec * RPM_PER_RADPS
        out[C_TM, k] = motor_torque
        out[C_GRADE, k] = sin_a
        out[C_MASS, k] = m
        out[C_PUSH, k] = cmd.lever_push_mm
        out[C_SEL, k] = cmd.lever_select_mm
        out[C_VPUSH, k] = cmd.valve_push_ma
        out[C_VSEL, k] = cmd.valve_select_ma
        out[C_X, k] = x
        out[C_FT, k] = traction
        out[C_FBRK, k] = friction_n
        out[C_FREG, k] = regen_n
        out[C_LMOT, k] = loss_m
        out[C_LINV, k] = loss_i
        out[C_PBAT, k] = p_el
        out[C_IBAT, k] = i_bat
        out[C_SOC, k] = soc
        out[C_TLIM, k] = t_lim
        out[C_THETA, k] = theta
        out[C_FLAGS, k] = flags
        out[C_VMEAS, k] = v_meas
        out[C_TMEAS, k] = torque_meas
        out[C_MEST, k] = pub[P_MASS]
        out[C_GEST, k] = pub[P_GRADE]
        out[C_GEST_T, k] = pub[P_GRADE_TABLE]
        out[C_GEST_M, k] = pub[P_GRADE_MODEL]
        out[C_MCONV, k] = pub[P_MASS_CONVERGED]
        out[C_PRESS, k] = press
        out[C_MVALID, k] = pub[P_MASS_VALID]
        out[C_GVALID, k] = pub[P_GRADE_VALID]
        out[C_GSTD, k] = pub[P_GRADE_STD]
        out[C_MSTD, k] = pub[P_MASS_STD]
        out[C_REFBY, k] = pub[P_REFUTED_BY]
        out[C_MLVL, k] = pub[P_MASS_LEVEL]
        out[C_GLVL, k] = pub[P_GRADE_LEVEL]
        out[C_OFF, k] = pub[P_OFFSET]
        out[C_UP, k] = pub[P_UP]
        out[C_DN, k] = pub[P_DN]
        out[C_NIN, k] = n_in_meas
        out[C_NOUT, k] = n_out_meas
        out[C_AMEAS, k] = accel_meas
        acc_prev = acc
        x += v_mid * dt_s
        v = v_new
