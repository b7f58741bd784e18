"""Shared helpers of the TCU tests."""

import numpy as np

from backend.tcu.defaults import paper_default_dataset
from calib_store.model import Dataset


def calibration(**values) -> Dataset:
    """``paper-default`` with the named scalar parameters changed (``MEST_ShiftCheckZ=0.0`` …)."""
    ds = paper_default_dataset()
    for name, v in values.items():
        ds.parameters[name].values = v
    return ds


def published_z(tr) -> np.ndarray:
    """|published mass error| / stated 1σ per sample of a trace (NaN while not published)."""
    v = tr["mass_est_valid"] > 0
    return np.where(v, np.abs(tr["mass_est_kg"] - tr["mass_kg"]) / tr["mass_est_std_kg"], np.nan)
