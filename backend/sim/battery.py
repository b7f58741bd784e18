"""Traction battery: open-circuit voltage over state of charge, internal resistance, and the BMS's current and
power limits for charge and discharge (an equivalent circuit of one voltage source and one resistor).

    P_terminal = V_oc(SOC) · I − R_int · I²        (I > 0 discharging)
    dSOC/dt    = −I / (3600 · Q)

The DC link asks for a power P (motor and inverter); the current follows from the quadratic,
I = (V_oc − √(V_oc² − 4·R_int·P)) / (2·R_int), the battery loses R_int·I² and its store gives V_oc·I.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from backend.truck.lookup import interp1


class BatteryParams(NamedTuple):
    """Pack of the simulated truck (not in the paper; a 210 kWh NMC pack of a 19–26 t distribution truck).

    192 cells in series (2 in parallel, 150 Ah each): 300 Ah, 700 V nominal. The cell OCV curve is a
    representative NMC/graphite curve (3.0 V empty, 3.65 V at half charge, 4.18 V full), not one
    manufacturer's datasheet. Internal resistance 0.08 Ω (0.8 mΩ per cell pair plus connectors).

    Attributes
    ----------
    capacity_ah : float
        Charge capacity Q, Ah.
    soc_axis, ocv_v : numpy.ndarray
        Open-circuit voltage of the pack over the state of charge (0–1), V.
    resistance_ohm : float
        Internal resistance R_int, Ω.
    max_discharge_a, max_charge_a : float
        Current limits (both > 0), A.
    power_soc_axis, max_discharge_power_w, max_charge_power_w : numpy.ndarray
        Power limits over the state of charge, W: discharge falls near empty, charge near full.
    soc_init : float
        State of charge at the start of a run.
    """

    capacity_ah: float = 300.0
    soc_axis: np.ndarray = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0])
    ocv_v: np.ndarray = 192.0 * np.array([3.00, 3.35, 3.45, 3.53, 3.58, 3.62, 3.65, 3.70, 3.79, 3.88, 3.99, 4.07, 4.18])
    resistance_ohm: float = 0.08
    max_discharge_a: float = 600.0
    max_charge_a: float = 400.0
    power_soc_axis: np.ndarray = np.array([0.0, 0.05, 0.1, 0.2, 0.8, 0.9, 0.95, 1.0])
    max_discharge_power_w: np.ndarray = np.array([0.0, 40e3, 150e3, 350e3, 350e3, 350e3, 350e3, 350e3])
    max_charge_power_w: np.ndarray = np.array([250e3, 250e3, 250e3, 250e3, 250e3, 120e3, 50e3, 0.0])
    soc_init: float = 0.8


PAPER_BATTERY = BatteryParams()


@njit(cache=True, error_model="numpy")
def ocv_v(p, soc):
    """Open-circuit voltage at ``soc``, V."""
    return interp1(soc, p.soc_axis, p.ocv_v)


@njit(cache=True, error_model="numpy")
def power_limits_w(p, soc):
    """``(max_discharge_w, max_charge_w)`` at the terminals (both ≥ 0): the SOC curves and the current limits."""
    v = ocv_v(p, soc)
    r = p.resistance_ohm
    dis = min(interp1(soc, p.power_soc_axis, p.max_discharge_power_w), v * p.max_discharge_a - r * p.max_discharge_a**2)
    # the most the terminals can deliver at all is V²/(4R)
    dis = min(dis, 0.25 * v * v / r)
    chg = min(interp1(soc, p.power_soc_axis, p.max_charge_power_w), v * p.max_charge_a + r * p.max_charge_a**2)
    return max(dis, 0.0), max(chg, 0.0)


@njit(cache=True, error_model="numpy")
def current_a(p, soc, power_w):
    """Current (A, > 0 discharging) at which the terminals give ``power_w`` (< 0: charging)."""
    v = ocv_v(p, soc)
    r = p.resistance_ohm
    disc = v * v - 4.0 * r * power_w
    if disc < 0.0:  # beyond the pack's maximum power: the limits keep the loop from asking for it
        disc = 0.0
    return (v - np.sqrt(disc)) / (2.0 * r)
