"""The controller's typed calibration and the one conversion from a stored dataset into it."""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

from backend.tcu import (
    adaptive,
    estimator_params,
    schedule,
    shift_execution,
    vehicle_model,
)
from backend.truck import powertrain
from calib_store.axes import resolve_axes
from calib_store.model import Dataset


class TcuCalibration(NamedTuple):
    """A calibration dataset, converted: what the TCU is calibrated with (each field documented in its own
    module) and the drive's data the dataset carries beside it.

    ``powertrain`` is not the TCU's: it is the motor controller's and vehicle controller's calibration
    (efficiency maps, the thermal torque limit, regeneration; ``backend.truck.powertrain``), which the plant
    runs on.  The controller (``backend.tcu.controller.tcu_step``) reads every field but that one; the
    loop hands ``powertrain`` to the plant and the rest to the controller.
    """

    schedule: schedule.ShiftSchedule
    amt: shift_execution.AmtCalibration
    vehicle: vehicle_model.VehicleModel
    estimator: estimator_params.EstimatorCalibration
    adaptive: adaptive.AdaptiveCalibration
    overspeed: schedule.OverspeedGuard
    # ---- the drive's, not the TCU's (the plant runs on it) ----
    powertrain: powertrain.PowertrainCalibration


def from_dataset(ds: Dataset) -> TcuCalibration:
    """Convert a calibration dataset into the typed calibration the simulator runs.

    Raises
    ------
    KeyError
        A parameter the TCU needs is missing (the message names it).
    ValueError
        A parameter has the wrong kind or size, or a curve's or map's shared axis (``x_ref``/``y_ref``)
        is missing or does not fit it (the message names both).
    """
    ds = resolve_axes(ds)  # a linked table runs on the breakpoints of its shared axis parameter
    return TcuCalibration(
        schedule=schedule.from_dataset(ds),
        amt=shift_execution.from_dataset(ds),
        vehicle=vehicle_model.from_dataset(ds),
        estimator=estimator_params.from_dataset(ds),
        adaptive=adaptive.from_dataset(ds),
        overspeed=schedule.overspeed_from_dataset(ds),
        powertrain=powertrain.from_dataset(ds),
    )


@lru_cache(maxsize=1)
def default_calibration() -> TcuCalibration:
    """The ``paper-default`` calibration, converted once per process."""
    from backend.tcu.defaults import paper_default_dataset

    return from_dataset(paper_default_dataset())
