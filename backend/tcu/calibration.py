"""The controller's typed calibration and the one conversion from a stored dataset into it."""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

from backend.tcu import (
    adaptive,
    estimators,
    powertrain,  # issue 11: drive efficiency, torque limits, regeneration
    schedule,
    shift_execution,
    vehicle_model,
)
from calib_store.model import Dataset


class TcuCalibration(NamedTuple):
    """Everything the TCU is calibrated with (each field documented in its own module)."""

    schedule: schedule.ShiftSchedule
    amt: shift_execution.AmtCalibration
    vehicle: vehicle_model.VehicleModel
    estimator: estimators.EstimatorCalibration
    adaptive: adaptive.AdaptiveCalibration
    # ---- issue 11: drive and overspeed protection ----
    powertrain: powertrain.PowertrainCalibration
    overspeed: schedule.OverspeedGuard


def from_dataset(ds: Dataset) -> TcuCalibration:
    """Convert a calibration dataset into the typed calibration the simulator runs.

    Raises
    ------
    KeyError
        A parameter the TCU needs is missing (the message names it).
    ValueError
        A parameter has the wrong kind or size.
    """
    return TcuCalibration(
        schedule=schedule.from_dataset(ds),
        amt=shift_execution.from_dataset(ds),
        vehicle=vehicle_model.from_dataset(ds),
        estimator=estimators.from_dataset(ds),
        adaptive=adaptive.from_dataset(ds),
        powertrain=powertrain.from_dataset(ds),
        overspeed=schedule.overspeed_from_dataset(ds),
    )


@lru_cache(maxsize=1)
def default_calibration() -> TcuCalibration:
    """The ``paper-default`` calibration, converted once per process."""
    from backend.tcu.defaults import paper_default_dataset

    return from_dataset(paper_default_dataset())
