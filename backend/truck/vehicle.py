"""Longitudinal vehicle dynamics (Eq. 1 of the paper) with the Table 1 parameters.

    Tm·ig·i0·ηT / rw = m·g·f·cos α + ½·CD·A·ρ·V² + m·g·sin α + δ·m·acc

The rotating masses make the inertial mass δ·m larger than the mass m that gravity and rolling
resistance act on (``equivalent_mass_kg``): in gear the rotor turns with the wheels,
δ·m = m + J_motor·(ig·i0)²/rw² + J_wheels/rw² (about 4,150 / 1,430 / 250 kg of rotor plus 381 kg of
wheels and axles in 1st / 2nd / 3rd); in neutral (the shift phases DISENGAGE to SYNC) the rotor is
decoupled and only the wheels' inertia remains. The rotor's inertia torque is taken as passing the
driveline without loss (the standard equivalent-mass idealisation).

Rolling resistance and brakes are Coulomb forces: they oppose motion, and at standstill they hold the
truck up to their full value, so a stopped truck neither creeps nor rolls back unless gravity (or the
motor) exceeds what they can hold.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

G_MPS2 = 9.81


class VehicleParams(NamedTuple):
    """Parameters of the simulated truck (the plant). Defaults: Table 1 of the paper.

    Attributes
    ----------
    mass_kg : float
        Vehicle mass (6,800 kg unloaded, 22,000 kg fully loaded).
    wheel_radius_m : float
        Dynamic wheel radius, 0.512 m.
    gear_ratios : numpy.ndarray
        Overall ratio per gear, final drive included: 55.75, 32.7, 13.68.
    final_drive : float
        Main reduction i0 (1: already in ``gear_ratios``).
    driveline_eff : float
        Driveline efficiency ηT, motor shaft to wheel. Not in the paper; 0.92, typical of a
        single-stage e-axle with a 3-speed dog-clutch AMT.
    roll_coeff : float
        Rolling resistance coefficient f, 0.0041.
    drag_coeff, frontal_area_m2, air_density_kgpm3 : float
        CD 0.56, A 7.92 m², ρ 1.225 kg/m³.
    max_brake_torque_nm : float
        Maximum service-brake torque at the wheels, 36,000 Nm.
    wheel_inertia_kgm2 : float
        Rotational inertia of all wheels, tyres, hubs, brake drums and axle shafts, referred to the
        wheel speed, kg·m². Not in the paper; 100 kg·m² (381 kg equivalent at rw 0.512 m): six
        22.5-inch steel wheels with 315/80 R22.5 tyres of about 14 kg·m² each (≈ 100 kg at a radius
        of gyration of ≈ 0.37 m), plus about 16 kg·m² of hubs, drums and shafts.
    """

    mass_kg: float = 22_000.0
    wheel_radius_m: float = 0.512
    gear_ratios: np.ndarray = np.array([55.75, 32.7, 13.68])
    final_drive: float = 1.0
    driveline_eff: float = 0.92
    roll_coeff: float = 0.0041
    drag_coeff: float = 0.56
    frontal_area_m2: float = 7.92
    air_density_kgpm3: float = 1.225
    max_brake_torque_nm: float = 36_000.0
    wheel_inertia_kgm2: float = 100.0


PAPER_VEHICLE = VehicleParams()
"""The truck of Table 1 (22 t); ``PAPER_VEHICLE._replace(mass_kg=...)`` for other loads."""

UNLOADED_MASS_KG = 6_800.0
LOADED_MASS_KG = 22_000.0


@njit(cache=True, error_model="numpy")
def aero_force_n(p, speed_mps):
    """Aerodynamic drag ½·ρ·CD·A·V·|V| in N (signed, opposing motion)."""
    return 0.5 * p.air_density_kgpm3 * p.drag_coeff * p.frontal_area_m2 * speed_mps * abs(speed_mps)


@njit(cache=True, error_model="numpy")
def wheel_force_n(p, motor_torque_nm, overall_ratio):
    """Tractive force at the wheels of a motor torque through ``overall_ratio`` = ig·i0 (N).

    Driving, the driveline loses (1 − ηT) of the motor power; regenerating, the wheel supplies the
    motor torque plus the losses. (It multiplied by ``p.final_drive`` again, while the loop passes
    the overall ratio: a vehicle with ``final_drive`` ≠ 1 got i0 twice in its traction force, and once
    in its motor speed and rotating mass.)
    """
    if motor_torque_nm >= 0.0:
        return motor_torque_nm * overall_ratio * p.driveline_eff / p.wheel_radius_m
    return motor_torque_nm * overall_ratio / (p.driveline_eff * p.wheel_radius_m)


@njit(cache=True, error_model="numpy")
def equivalent_mass_kg(p, mass_kg, rotor_inertia_kgm2, ratio):
    """Inertial mass δ·m (kg) of the truck of ``mass_kg`` with the rotor coupled through ``ratio``.

    δ·m = m + J_rotor·ratio²/rw² + J_wheels/rw², ``ratio`` the overall ratio ig·i0 (0 in neutral:
    the rotor is decoupled, only the wheels' inertia remains).
    """
    rw2 = p.wheel_radius_m * p.wheel_radius_m
    return mass_kg + (rotor_inertia_kgm2 * ratio * ratio + p.wheel_inertia_kgm2) / rw2


@njit(cache=True, error_model="numpy")
def step_speed(p, speed_mps, traction_n, brake_n, grade_sin, dt_s, mass_kg, inertial_mass_kg):
    """Advance the speed by one explicit step of Eq. 1 and return ``(new_speed_mps, accel_mps2)``.

    ``traction_n`` is the wheel force of the motor; ``brake_n`` ≥ 0 the service brake force;
    ``mass_kg`` the mass gravity and rolling resistance act on, ``inertial_mass_kg`` the
    equivalent mass δ·m that is accelerated (``equivalent_mass_kg``). The Coulomb forces
    (rolling resistance, brakes) hold a stopped truck up to their magnitude and never push it
    through zero: a step that would reverse the motion stops the truck instead.
    """
    cos_a = np.sqrt(1.0 - grade_sin * grade_sin)
    coulomb_n = mass_kg * G_MPS2 * p.roll_coeff * cos_a + brake_n
    active_n = traction_n - aero_force_n(p, speed_mps) - mass_kg * G_MPS2 * grade_sin
    if speed_mps == 0.0:
        if abs(active_n) <= coulomb_n:
            return 0.0, 0.0
        net_n = active_n - np.sign(active_n) * coulomb_n
    else:
        net_n = active_n - np.sign(speed_mps) * coulomb_n
    accel = net_n / inertial_mass_kg
    new_speed = speed_mps + accel * dt_s
    if speed_mps != 0.0 and new_speed * speed_mps < 0.0:
        # the Coulomb forces stop the truck within this step; whether it then moves the other
        # way is decided by the standstill balance of the next step
        accel = -speed_mps / dt_s
        new_speed = 0.0
    return new_speed, accel
