"""Motor and inverter losses: a physics-based loss model of a permanent-magnet drive, its efficiency maps,
and the compiled loss lookup the simulation loop uses.

The loss model (``PmsmLossModel``, documented with its sources in ``docs/ENERGY.md``) gives the
losses of a 180 kW / 580 Nm peak, 350 Nm rated interior PMSM and its IGBT inverter at a shaft speed ω and
a torque T (either sign: generating is the same map mirrored, with the same currents)::

    currents     I_q = T / k_t,  I_d = I_ch · max(0, 1 − ω_v/ω)  (field weakening above ω_v),
                 I = √(I_q² + I_d²)                              (phase current, A rms)
    copper       P_cu  = 3 · R_ph · I²
    iron         P_fe  = (k_h · ω + k_e · ω²) · ψ²,  ψ² = min(1, ω_v/ω)   (hysteresis and eddy currents,
                 the flux falling in field weakening)
    mechanical   P_mech = k_f · ω + k_w · ω³                      (bearing friction and windage)
    inverter     P_inv = 3 · (V_0 · (2√2/π) · I + r_on · I²) + k_sw · V_dc · I   (conduction, switching)

Efficiencies: motoring η = T·ω / (T·ω + P_loss); generating η = (|T|·ω − P_loss) / (|T|·ω). The
calibration dataset carries the two efficiency maps (motor, inverter) over speed × signed torque and the
zero-torque (spin) losses over speed; ``loss_grid_w`` turns them back into a loss grid (W) over the same
axes with a 0 Nm column, which ``loss_w`` interpolates bilinearly in the loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.truck.lookup import bracket

RPM_PER_RADPS = 30.0 / np.pi

EFF_SPEED_RPM = np.array(
    [
        250.0,
        500.0,
        1000.0,
        1500.0,
        2000.0,
        3000.0,
        4000.0,
        5000.0,
        6000.0,
        7000.0,
        8000.0,
        9000.0,
        10_000.0,
        11_000.0,
        12_000.0,
    ]
)
"""Speed axis of the efficiency maps, rpm (below 250 rpm the losses fall to the current-dependent part)."""
_T_POS = [10.0, 25.0, 50.0, 75.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 450.0, 500.0, 580.0]
EFF_TORQUE_NM = np.array([-t for t in reversed(_T_POS)] + _T_POS)
"""Torque axis of the efficiency maps, Nm: generating (negative) and motoring (positive), no 0 Nm
(an efficiency is undefined there; the spin-loss curves carry the zero-torque losses)."""
EFF_MIN = 0.05


class PmsmLossModel(NamedTuple):
    """Loss model of the drive motor and its inverter (constants chosen, see ``docs/ENERGY.md``).

    Attributes
    ----------
    torque_constant_nm_per_a : float
        k_t, Nm per A rms of torque-producing current (580 Nm at 450 A).
    phase_resistance_ohm : float
        R_ph per phase, hot winding.
    field_weakening_speed_rpm : float
        ω_v, speed above which the back-EMF reaches the voltage limit and d-axis current is needed.
    characteristic_current_a : float
        I_ch = ψ_PM / L_d, the d-axis current that would cancel the magnet flux.
    hysteresis_w_per_radps, eddy_w_per_radps2 : float
        k_h, k_e: iron losses at full flux.
    friction_w_per_radps, windage_w_per_radps3 : float
        k_f, k_w: bearing friction and windage.
    igbt_knee_v, igbt_resistance_ohm : float
        V_0 and r_on of one switch plus diode (conduction losses).
    switching_w_per_va : float
        k_sw: switching energy per cycle times the switching frequency, per A of phase current and V of
        DC link.
    dc_voltage_v : float
        DC-link voltage the map is computed at (the battery's nominal voltage).
    """

    torque_constant_nm_per_a: float = 580.0 / 450.0
    phase_resistance_ohm: float = 0.015
    field_weakening_speed_rpm: float = 4_000.0
    characteristic_current_a: float = 220.0
    hysteresis_w_per_radps: float = 3.5
    eddy_w_per_radps2: float = 0.005
    friction_w_per_radps: float = 0.25
    windage_w_per_radps3: float = 3.0e-7
    igbt_knee_v: float = 0.8
    igbt_resistance_ohm: float = 0.0018
    switching_w_per_va: float = 0.008
    dc_voltage_v: float = 700.0


PAPER_LOSS_MODEL = PmsmLossModel()


def losses_w(model: PmsmLossModel, speed_rpm, torque_nm) -> tuple[np.ndarray, np.ndarray]:
    """Motor and inverter losses (W) at ``speed_rpm`` (≥ 0) and ``torque_nm`` (either sign), broadcast."""
    w = np.abs(np.asarray(speed_rpm, dtype=float)) / RPM_PER_RADPS
    t = np.abs(np.asarray(torque_nm, dtype=float))
    w_v = model.field_weakening_speed_rpm / RPM_PER_RADPS
    iq = t / model.torque_constant_nm_per_a
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(w > w_v, w_v / np.maximum(w, 1e-9), 1.0)
    i_d = model.characteristic_current_a * np.maximum(0.0, 1.0 - ratio)
    i = np.sqrt(iq * iq + i_d * i_d)
    copper = 3.0 * model.phase_resistance_ohm * i * i
    iron = (model.hysteresis_w_per_radps * w + model.eddy_w_per_radps2 * w * w) * ratio
    mech = model.friction_w_per_radps * w + model.windage_w_per_radps3 * w**3
    inverter = (
        3.0 * (model.igbt_knee_v * 2.0 * np.sqrt(2.0) / np.pi * i + model.igbt_resistance_ohm * i * i)
        + model.switching_w_per_va * model.dc_voltage_v * i
    )
    return copper + iron + mech, inverter


def efficiency_maps(
    model: PmsmLossModel = PAPER_LOSS_MODEL, speed_rpm=EFF_SPEED_RPM, torque_nm=EFF_TORQUE_NM
) -> tuple[np.ndarray, np.ndarray]:
    """Motor and inverter efficiency maps ``[i_torque, i_speed]`` (fractions) from the loss model.

    Motoring (T > 0): the motor turns electrical into shaft power, η_m = P_shaft / (P_shaft + P_motor),
    and the inverter η_i = P_ac / (P_ac + P_inv). Generating (T < 0): the power flows the other way,
    η_m = (P_shaft − P_motor) / P_shaft, η_i = (P_ac − P_inv) / P_ac. Clipped at ``EFF_MIN``.
    """
    s, t = np.meshgrid(np.asarray(speed_rpm, float), np.asarray(torque_nm, float))
    p_motor, p_inv = losses_w(model, s, t)
    p_shaft = np.abs(t) * s / RPM_PER_RADPS
    motoring = t > 0
    p_ac = np.where(motoring, p_shaft + p_motor, p_shaft - p_motor)
    eta_m = np.where(motoring, p_shaft / (p_shaft + p_motor), (p_shaft - p_motor) / p_shaft)
    eta_i = np.where(motoring, p_ac / (p_ac + p_inv), (p_ac - p_inv) / np.maximum(p_ac, 1e-9))
    eta_i = np.where(~motoring & (p_ac <= 0), EFF_MIN, eta_i)
    return np.clip(eta_m, EFF_MIN, 1.0), np.clip(eta_i, EFF_MIN, 1.0)


def spin_losses_w(model: PmsmLossModel = PAPER_LOSS_MODEL, speed_rpm=EFF_SPEED_RPM) -> tuple[np.ndarray, np.ndarray]:
    """Motor and inverter losses at zero torque over ``speed_rpm`` (W): iron, friction and windage, and the
    field-weakening current above ω_v."""
    return losses_w(model, np.asarray(speed_rpm, float), 0.0 * np.asarray(speed_rpm, float))


def loss_grid_w(speed_rpm, torque_nm, eta_motor, eta_inverter, spin_motor_w, spin_inverter_w):
    """Loss grids (W) of motor and inverter over ``speed_rpm`` × (``torque_nm`` with a 0 Nm column).

    The inverse of ``efficiency_maps``: from the efficiencies at each signed torque and the zero-torque
    losses. Returns ``(speed_axis_rpm, torque_axis_nm, motor_loss[i_torque, i_speed], inverter_loss[...])``;
    the speed axis gains a 0 rpm column (current-dependent losses only) if it starts above 0.
    """
    s = np.asarray(speed_rpm, float)
    t = np.asarray(torque_nm, float)
    eta_m = np.clip(np.asarray(eta_motor, float), EFF_MIN, 1.0)
    eta_i = np.clip(np.asarray(eta_inverter, float), EFF_MIN, 1.0)
    ss, tt = np.meshgrid(s, t)
    p_shaft = np.abs(tt) * ss / RPM_PER_RADPS
    motoring = tt > 0
    p_motor = np.where(motoring, p_shaft * (1.0 / eta_m - 1.0), p_shaft * (1.0 - eta_m))
    p_ac = np.where(motoring, p_shaft + p_motor, p_shaft - p_motor)
    p_inv = np.where(motoring, p_ac * (1.0 / eta_i - 1.0), np.abs(p_ac) * (1.0 - eta_i))
    k = int(np.searchsorted(t, 0.0))
    axis = np.concatenate([t[:k], [0.0], t[k:]])
    spin_m = np.asarray(spin_motor_w, float)
    spin_i = np.asarray(spin_inverter_w, float)
    motor = np.vstack([p_motor[:k], spin_m[None, :], p_motor[k:]])
    inverter = np.vstack([p_inv[:k], spin_i[None, :], p_inv[k:]])
    if s[0] > 0.0:
        # at standstill only the current-dependent losses remain: the first speed's losses without its
        # spin losses (which fall to zero with the speed)
        motor = np.hstack([np.maximum(motor[:, :1] - spin_m[0], 0.0), motor])
        inverter = np.hstack([np.maximum(inverter[:, :1] - spin_i[0], 0.0), inverter])
        s = np.concatenate([[0.0], s])
    return s, axis, np.ascontiguousarray(motor), np.ascontiguousarray(inverter)


@njit(cache=True, inline="always", error_model="numpy")
def interp2(x, y, xp, yp, table):
    """Bilinear interpolation of ``table[iy, ix]`` over ``(xp, yp)`` at ``(x, y)``, clamped at the edges."""
    x = min(max(x, xp[0]), xp[xp.size - 1])
    y = min(max(y, yp[0]), yp[yp.size - 1])
    i = bracket(xp, x)
    j = bracket(yp, y)
    tx = (x - xp[i]) / (xp[i + 1] - xp[i])
    ty = (y - yp[j]) / (yp[j + 1] - yp[j])
    a = table[j, i] + tx * (table[j, i + 1] - table[j, i])
    b = table[j + 1, i] + tx * (table[j + 1, i + 1] - table[j + 1, i])
    return a + ty * (b - a)
