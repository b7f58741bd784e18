"""The TCU's measurement record: what the estimators see each 10 ms step, and nothing more.

The same record is built by the simulator kernel every step and by :func:`measurements_from_trace`
from a recorded trace (or log), so that one compiled ``estimator_step`` runs on both.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# the shift phases as the AMT reports them: its state machine's own codes
from backend.tcu.shift_execution import DISENGAGE as PH_DISENGAGE
from backend.tcu.shift_execution import ENGAGE as PH_ENGAGE
from backend.tcu.shift_execution import IN_GEAR as PH_IN_GEAR
from backend.tcu.shift_execution import SELECT as PH_SELECT
from backend.tcu.shift_execution import SYNC as PH_SYNC
from backend.tcu.shift_execution import TORQUE_DOWN as PH_TORQUE_DOWN
from backend.tcu.shift_execution import TORQUE_UP as PH_TORQUE_UP

__all__ = [
    "PH_DISENGAGE",
    "PH_ENGAGE",
    "PH_IN_GEAR",
    "PH_SELECT",
    "PH_SYNC",
    "PH_TORQUE_DOWN",
    "PH_TORQUE_UP",
    "MeasurementLog",
    "SignalLog",
    "TcuMeasurement",
    "TcuSignals",
    "measurement_log",
    "measurements_from_trace",
    "signal_log",
    "signals_from_trace",
]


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


def _same_length(arrs: dict[str, np.ndarray], n: int) -> None:
    """``ValueError`` naming the first array that is not one-dimensional with ``n`` samples."""
    for name, a in arrs.items():
        if a.ndim != 1 or a.size != n:
            raise ValueError(f"{name}: expected {n} samples (1-D), got shape {a.shape}")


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
    _same_length(arrs, n)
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


class TcuSignals(NamedTuple):
    """What reaches the TCU in one step: its sensors and the vehicle network (no state of its own).

    The controller (``backend.tcu.controller.tcu_step``) adds the gear and shift phase it knows itself to
    make the estimators' :class:`TcuMeasurement`.

    Attributes
    ----------
    speed_kmh : float
        Vehicle speed from the output-shaft sensor (noisy, quantised), km/h.
    torque_nm : float
        Motor torque from the vehicle network (noisy, quantised, delayed), Nm.
    pedal_pct, brake_pct : float
        Accelerator and brake pedal, %.
    brake_pressure_bar : float
        Brake pressure from the vehicle network, bar (NaN: no signal).
    input_speed_rpm : float
        The gearbox's input-shaft (motor) speed from its tone wheel, rpm (a magnitude; 0 below the wheel's
        lowest speed).
    output_speed_rpm : float
        The output-shaft speed, rpm, likewise: the synchronisation's target and the shift decisions' speed.
    accel_mps2 : float
        The longitudinal accelerometer in the TCU's housing (specific force ``a + g·sin α`` with its bias and
        mounting angle), m/s²; NaN on a truck without one.
    """

    speed_kmh: float
    torque_nm: float
    pedal_pct: float
    brake_pct: float
    brake_pressure_bar: float
    input_speed_rpm: float
    output_speed_rpm: float
    accel_mps2: float = np.nan


class SignalLog(NamedTuple):
    """A recorded sequence of :class:`TcuSignals` as arrays (one entry per step)."""

    speed_kmh: np.ndarray
    torque_nm: np.ndarray
    pedal_pct: np.ndarray
    brake_pct: np.ndarray
    brake_pressure_bar: np.ndarray
    input_speed_rpm: np.ndarray
    output_speed_rpm: np.ndarray
    accel_mps2: np.ndarray

    def __len__(self) -> int:  # number of steps
        return int(self.speed_kmh.size)


def signal_log(
    speed_kmh,
    torque_nm,
    pedal_pct,
    brake_pct,
    input_speed_rpm,
    output_speed_rpm,
    brake_pressure_bar=None,
    accel_mps2=None,
) -> SignalLog:
    """A validated :class:`SignalLog` from array-likes of equal length (``brake_pressure_bar`` and
    ``accel_mps2`` may be omitted: NaN throughout, no such signal).

    Raises
    ------
    ValueError
        Arrays of different lengths or not one-dimensional, or a value that is not finite where one must be
        (naming the field).
    """
    n = np.size(speed_kmh)
    arrs = {
        "speed_kmh": speed_kmh,
        "torque_nm": torque_nm,
        "pedal_pct": pedal_pct,
        "brake_pct": brake_pct,
        "brake_pressure_bar": np.full(n, np.nan) if brake_pressure_bar is None else brake_pressure_bar,
        "input_speed_rpm": input_speed_rpm,
        "output_speed_rpm": output_speed_rpm,
        "accel_mps2": np.full(n, np.nan) if accel_mps2 is None else accel_mps2,
    }
    out = {name: np.ascontiguousarray(a, dtype=np.float64) for name, a in arrs.items()}
    _same_length(out, n)
    for name, a in out.items():
        if name not in ("brake_pressure_bar", "accel_mps2") and not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: sample {int(np.argmin(np.isfinite(a)))} is not a finite number")
    return SignalLog(**out)


def signals_from_trace(trace: dict[str, np.ndarray]) -> SignalLog:
    """The signals the TCU read during a simulated run, from its trace: its measured columns."""
    return signal_log(
        trace["speed_meas_kmh"],
        trace["torque_meas_nm"],
        trace["pedal_pct"],
        trace["brake_pct"],
        trace["input_speed_meas_rpm"],
        trace["output_speed_meas_rpm"],
        trace.get("brake_pressure_bar"),
        trace.get("accel_meas_mps2"),
    )
