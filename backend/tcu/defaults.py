"""The ``paper-default`` calibration dataset: the paper's truck and strategy, assembled from the
parameters each TCU module declares (the only place where calibration defaults are written)."""

from __future__ import annotations

from functools import lru_cache

from backend.tcu import (
    adaptive,
    estimator_params,
    fuzzy,
    schedule,
    shift_execution,
    vehicle_model,
)
from backend.truck import powertrain  # the drive's parameters, which the dataset carries beside the TCU's
from calib_store.model import Dataset

PAPER_DEFAULT_NAME = "paper-default"


@lru_cache(maxsize=1)
def _paper_default_json() -> str:
    params = [
        *schedule.parameters(),
        *shift_execution.parameters(),
        *vehicle_model.parameters(),
        *estimator_params.parameters(),
        *adaptive.parameters(),
        # ---- issue 11: drive efficiency, torque limits, regeneration, overspeed protection ----
        *powertrain.parameters(),
        *schedule.overspeed_parameters(),
    ]
    fs = fuzzy.default_fuzzy_system()
    ds = Dataset(parameters={p.name: p for p in params}, fuzzy=fs)
    return fuzzy.with_compiled_offset_map(ds).model_dump_json()


def paper_default_dataset() -> Dataset:
    """A fresh copy of the ``paper-default`` dataset (with its compiled fuzzy offset map)."""
    return Dataset.model_validate_json(_paper_default_json())
