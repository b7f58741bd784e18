"""The TCU's measurement record: what the estimators see each 10 ms step, and nothing more.

The same record is built by the simulator kernel every step and by :func:`measurements_from_trace`
from a recorded trace (or log), so that one compiled ``estimator_step`` runs on both.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# shift phases as the AMT reports them (see backend.sim.amt)
PH_IN_GEAR, PH_TORQUE_DOWN, PH_DISENGAGE, PH_SELECT, PH_SYNC, PH_ENGAGE, PH_TORQUE_UP = 0, 1, 2, 3, 4, 5, 6


class TcuMeasurement(NamedTuple):
    """One sample of the TCU inputs.

    Attributes
    ----------
    speed_kmh : float
        Vehicle speed from the output-shaft sensor (noisy, quantised), km/h.
    torque_nm : float
        Motor torque from the vehicle network (noisy, quantised, delayed), Nm.
    gear : int
        Engaged gear 1..3 as the TCU knows it (during a shift: the gear whose dog clutch meshes).
    shift_phase : int
        Shift phase code (0 in gear, 1 torque down, 2 disengage, 3 select, 4 sync, 5 engage,
        6 torque up): 2..4 mean the gearbox is in neutral and no torque reaches the wheels.
    pedal_pct : float
        Accelerator pedal, %.
    brake_pct : float
        Brake pedal, %.
    brake_pressure_bar : float
        Brake pressure as the brake system puts it on the vehicle network, bar (NaN: no signal).
    """

    speed_kmh: float
    torque_nm: float
    gear: int
    shift_phase: int
    pedal_pct: float
    brake_pct: float
    brake_pressure_bar: float = np.nan


class MeasurementLog(NamedTuple):
    """A recorded sequence of :class:`TcuMeasurement` as arrays (one entry per step)."""

    speed_kmh: np.ndarray
    torque_nm: np.ndarray
    gear: np.ndarray
    shift_phase: np.ndarray
    pedal_pct: np.ndarray
    brake_pct: np.ndarray
    brake_pressure_bar: np.ndarray

    def __len__(self) -> int:  # number of steps
        return int(self.speed_kmh.size)

    def record(self, k: int) -> TcuMeasurement:
        """Step ``k`` as a :class:`TcuMeasurement`."""
        return TcuMeasurement(
            float(self.speed_kmh[k]),
            float(self.torque_nm[k]),
            int(self.gear[k]),
            int(self.shift_phase[k]),
            float(self.pedal_pct[k]),
            float(self.brake_pct[k]),
            float(self.brake_pressure_bar[k]),
        )


def measurement_log(
    speed_kmh, torque_nm, gear, shift_phase, pedal_pct, brake_pct, brake_pressure_bar=None
) -> MeasurementLog:
    """A validated :class:`MeasurementLog` from array-likes of equal length.

    ``brake_pressure_bar`` may be omitted (a log without the brake signal: NaN throughout).

    Raises
    ------
    ValueError
        Arrays of different lengths, a gear outside 1..3 or a phase outside 0..6 (naming the field).
    """
    arrs = {
        "speed_kmh": np.ascontiguousarray(speed_kmh, dtype=np.float64),
        "torque_nm": np.ascontiguousarray(torque_nm, dtype=np.float64),
        "gear": np.ascontiguousarray(np.round(np.asarray(gear, dtype=np.float64)), dtype=np.int64),
        "shift_phase": np.ascontiguousarray(np.round(np.asarray(shift_phase, dtype=np.float64)), dtype=np.int64),
        "pedal_pct": np.ascontiguousarray(pedal_pct, dtype=np.float64),
        "brake_pct": np.ascontiguousarray(brake_pct, dtype=np.float64),
        "brake_pressure_bar": np.ascontiguousarray(
            np.full(np.shape(speed_kmh), np.nan) if brake_pressure_bar is None else brake_pressure_bar, dtype=np.float64
        ),
    }
    n = arrs["speed_kmh"].size
    for name, a in arrs.items():
        if a.ndim != 1 or a.size != n:
            raise ValueError(f"{name}: expected {n} samples (1-D), got shape {a.shape}")
    if n and (arrs["gear"].min() < 1 or arrs["gear"].max() > 3):
        raise ValueError("gear: values must be 1..3")
    if n and (arrs["shift_phase"].min() < 0 or arrs["shift_phase"].max() > 6):
        raise ValueError("shift_phase: values must be 0..6")
    return MeasurementLog(**arrs)


def measurements_from_trace(trace: dict[str, np.ndarray]) -> MeasurementLog:
    """The measurement records the TCU saw during a simulated run, from its trace.

    The trace records the shift phase each step executes and the gear engaged after it; the TCU
    reads both before the step: the gear it saw at step ``k`` is the trace's at ``k - 1`` (first
    step: 1st gear), the phase is the trace's at ``k`` except on the step a shift starts (the TCU
    still read "in gear"). Speed and torque are the trace's measured columns.
    """
    gear = np.asarray(trace["gear"], dtype=np.float64)
    phase = np.asarray(trace["shift_phase"], dtype=np.float64)
    gear_seen = np.concatenate(([1.0], gear[:-1]))
    prev = np.concatenate(([PH_IN_GEAR], phase[:-1]))
    phase_seen = np.where((phase == PH_TORQUE_DOWN) & (prev == PH_IN_GEAR), PH_IN_GEAR, phase)
    return measurement_log(
        trace["speed_meas_kmh"],
        trace["torque_meas_nm"],
        gear_seen,
        phase_seen,
        trace["pedal_pct"],
        trace["brake_pct"],
        trace.get("brake_pressure_bar"),
    )
