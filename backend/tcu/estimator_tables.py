"""The paper's two gradient tables (``GEST_DaccComp_mps2``, ``GEST_GradeTable_sin``): their axes, the
tables Eq. 1 implies, and the auto-calibrated defaults with how they are made.

The defaults are fitted by :func:`backend.sim.autocal.autocal` on simulated runs of the TCU in the loop, so
they depend on the estimators: after a change of the estimators or of their defaults they are made again
with the generator below and pasted here (``tests/tcu/test_default_tables.py``, slow, fails while they are
stale).
"""

from __future__ import annotations

import numpy as np

from backend.truck.vehicle import PAPER_VEHICLE, UNLOADED_MASS_KG

COMP_MASS_AXIS_KG = (6800.0, 8000.0, 9500.0, 11000.0, 13000.0, 15000.0, 17500.0, 20000.0, 22000.0)
COMP_ACC0_AXIS_MPS2 = (-1.0, 0.0, 1.0, 2.0, 4.0, 6.0, 9.0)
GRADE_DACC_AXIS_MPS2 = (-3.0, -1.5, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 3.5)


def physical_tables(
    m0_kg: float = UNLOADED_MASS_KG, roll_coeff: float = PAPER_VEHICLE.roll_coeff
) -> tuple[np.ndarray, np.ndarray]:
    """The tables Eq. 1 implies (the starting point of the auto-calibration).

    Returns ``comp[iy, ix] = (acc0 + g·f)·(1 − m0/m)`` over (acc0, mass) and
    ``sin α(Δa_c)`` with ``Δa_c = g·(sin α + f·(cos α − 1))``.
    """
    g = 9.81
    m = np.asarray(COMP_MASS_AXIS_KG)
    a0 = np.asarray(COMP_ACC0_AXIS_MPS2)
    comp = (a0[:, None] + g * roll_coeff) * (1.0 - m0_kg / m[None, :])
    d = np.asarray(GRADE_DACC_AXIS_MPS2)
    s = np.linspace(-0.5, 0.5, 20001)
    dc = g * (s + roll_coeff * (np.sqrt(1 - s * s) - 1.0))
    return comp, np.interp(d, dc, s)


GENERATOR = "shiftcal autocal --print-defaults"
"""How the pasted defaults below are made: ``backend.sim.autocal``'s default sweep (``SweepSpec()``: 7 masses
× 7 gradients × 3 pedal levels, seed 0, ridge 200 towards Eq. 1, runs whose mass estimate was more than 3 %
off left out) on the ``paper-default`` calibration, printed by ``defaults_source`` with 5 decimals."""

# Auto-calibrated defaults — generated with GENERATOR and pasted here. Regenerate after changing the
# estimator (the slow test tests/tcu/test_default_tables.py says when).
_AUTOCAL_COMP = (
    (0.00000, -0.14397, -0.27278, -0.36646, -0.45774, -0.52468, -0.58684, -0.63345, -0.66312),
    (-0.00014, 0.00681, 0.01091, 0.01680, 0.01937, 0.02298, 0.02486, 0.02734, 0.02856),
    (-0.00204, 0.16381, 0.29805, 0.40133, 0.49482, 0.57307, 0.63679, 0.68687, 0.71954),
    (-0.00213, 0.33116, 0.59455, 0.79528, 0.97742, 1.11688, 1.25420, 1.34755, 1.41074),
    (-0.00100, 0.61331, 1.16068, 1.56476, 1.94413, 2.21012, 2.47974, 2.66822, 2.79486),
    (0.00000, 0.90603, 1.71669, 2.30837, 2.88287, 3.30423, 3.69969, 3.98295, 4.17841),
    (0.00000, 1.35603, 2.56933, 3.45172, 4.31149, 4.94199, 5.52745, 5.96655, 6.24597),
)
_AUTOCAL_GRADE = (-0.30561, -0.15286, -0.05088, -0.00006, 0.05113, 0.10192, 0.15263, 0.20371, 0.35703)


def default_tables() -> tuple[np.ndarray, np.ndarray]:
    """The default compensation map and gradient curve (auto-calibrated, or Eq. 1 if not yet)."""
    comp, grade = physical_tables()
    if _AUTOCAL_COMP is not None:
        comp = np.asarray(_AUTOCAL_COMP, dtype=float)
    if _AUTOCAL_GRADE is not None:
        grade = np.asarray(_AUTOCAL_GRADE, dtype=float)
    return comp, grade
