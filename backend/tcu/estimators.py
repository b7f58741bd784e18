"""Online estimation of vehicle mass and road gradient from what the TCU sees (paper section 3): the
estimators' public names, gathered from the modules that own them.

Inputs each step: a :class:`~backend.tcu.measurement.TcuMeasurement` — measured speed (output
shaft), motor torque from the network (delayed, noisy), engaged gear, shift phase, pedal, brake.
Never the plant's mass or gradient. Outputs in the state vector: ``E_MASS`` (kg),
``E_GRADE_TABLE`` (sin α, the paper's calibration tables), ``E_GRADE_MODEL`` (sin α, Kalman
filter on the vehicle model) and ``E_GRADE`` (the one ``GEST_Source`` selects). Both gradient
estimators always run.

Where each concern lives (this module only re-exports):

- ``estimator_params``: the parameters the estimators declare, :class:`EstimatorCalibration`,
  ``parameters()`` and ``from_dataset``;
- ``estimator_tables``: the paper's gradient tables, the tables Eq. 1 implies and the auto-calibrated
  defaults (made by ``backend.sim.autocal``);
- ``estimator_state``: the state array's named slots (``E_*``, ``EST_STATE_SIZE``);
- ``estimator_step``: the 10 ms step (alignment, forces, the filters, the launch fit, the tests, the
  outputs), its pipeline described there;
- ``mass_estimator`` (mass and road load, jointly), ``grade_estimator`` (the tables' method),
  ``launch_fit`` (each launch fitted whole), ``road_modes`` (the road's slow and fast modes) and
  ``model_checks`` (the shift, launch and road tests);
- ``estimator_replay``: ``estimate_log``, the same step over a recorded :class:`MeasurementLog` (not
  re-exported here: it falls back on the default calibration, which imports the estimators' parameters).

Everything that runs per step is ``numba.njit``: the simulator kernel calls :func:`estimator_step` each
step through ``backend.tcu.controller``.
"""

from __future__ import annotations

from backend.tcu.estimator_params import (
    GROUP_GRADE,
    GROUP_MASS,
    EstimatorCalibration,
    from_dataset,
    parameters,
    table_parameters,
)
from backend.tcu.estimator_state import (
    E_ACC,
    E_FNET,
    E_GRADE,
    E_GRADE_MODEL,
    E_GRADE_STD,
    E_GRADE_TABLE,
    E_GRADE_VALID,
    E_MASS,
    E_MASS_CONVERGED,
    E_MASS_VALID,
    EST_STATE_SIZE,
)
from backend.tcu.estimator_step import (
    estimator_init,
    estimator_step,
    mass_published_rel_std,
    refutations,
    rotating_mass_kg,
)
from backend.tcu.estimator_tables import (
    COMP_ACC0_AXIS_MPS2,
    COMP_MASS_AXIS_KG,
    GRADE_DACC_AXIS_MPS2,
    default_tables,
    physical_tables,
)

__all__ = [
    "EST_STATE_SIZE",
    "E_MASS",
    "E_GRADE_TABLE",
    "E_GRADE_MODEL",
    "E_GRADE",
    "E_MASS_CONVERGED",
    "E_MASS_VALID",
    "E_GRADE_VALID",
    "E_GRADE_STD",
    "E_FNET",
    "E_ACC",
    "rotating_mass_kg",
    "EstimatorCalibration",
    "GROUP_MASS",
    "GROUP_GRADE",
    "parameters",
    "from_dataset",
    "table_parameters",
    "COMP_MASS_AXIS_KG",
    "COMP_ACC0_AXIS_MPS2",
    "GRADE_DACC_AXIS_MPS2",
    "physical_tables",
    "default_tables",
    "estimator_init",
    "estimator_step",
    "mass_published_rel_std",
    "refutations",
]
