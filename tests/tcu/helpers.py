"""Shared helpers of the TCU tests."""

from backend.tcu.defaults import paper_default_dataset
from calib_store.model import Dataset


def calibration(**values) -> Dataset:
    """``paper-default`` with the named scalar parameters changed (``MEST_ShiftCheckZ=0.0`` …)."""
    ds = paper_default_dataset()
    for name, v in values.items():
        ds.parameters[name].values = v
    return ds
