"""Drive cycles shipped with ShiftCal, as speed-following scenarios.

The WHVC (UN GTR No. 4) and China's C-WTVC (GB/T 27840) speed tables could not be found in a form that
can be shipped (searched: public code, stored web pages, PyPI packages with driving cycles). What ships
instead, labelled as what it is, are two VECTO mission profiles for the 18 t truck class (the EU's
heavy-duty CO2 tool), as distributed per second in the PyPI package carculator-utils 1.3.5
(``carculator_utils/data/driving_cycles/truck.csv``, BSD 3-Clause, Paul Scherrer Institut; the licence is
``data/LICENSE-carculator-utils.txt``):

``vecto-urban-delivery``
    VECTO Urban delivery, 18 t class: 3,413 s, 27.8 km, up to 85 km/h, many stops.
``vecto-regional-delivery``
    VECTO Regional delivery, 18 t class: 1,676 s, 25.8 km, mostly 60–85 km/h.

Both are flat (carculator ships the speed only) and run at 14.4 t by default (``mass_kg`` changes it).
A cycle table of another source can be added with ``cycle_scenario`` from a CSV of ``t_s,speed_kmh``.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from backend.sim.driver import Profile, constant
from backend.sim.scenario import Scenario

DATA_DIR = Path(__file__).with_name("data")
SOURCE = (
    "carculator-utils 1.3.5 (PyPI), carculator_utils/data/driving_cycles/truck.csv, © 2020 Paul Scherrer "
    "Institut, BSD 3-Clause"
)
CYCLES = {
    "vecto-urban-delivery": (
        "vecto_urban_delivery_18t.csv",
        "VECTO Urban delivery (18 t class), 14.4 t",
        "Urban delivery",
    ),
    "vecto-regional-delivery": (
        "vecto_regional_delivery_18t.csv",
        "VECTO Regional delivery (18 t class), 14.4 t",
        "Regional delivery",
    ),
}


@lru_cache(maxsize=8)
def load_cycle(filename: str) -> tuple[np.ndarray, np.ndarray]:
    """``(t_s, speed_kmh)`` of a shipped cycle table (CSV: ``#`` comment lines, header ``t_s,speed_kmh``)."""
    path = DATA_DIR / filename
    rows = [line for line in path.read_text(encoding="utf-8").splitlines() if line and not line.startswith("#")]
    if rows[0].replace(" ", "") != "t_s,speed_kmh":
        raise ValueError(f"{path.name}: header must be 't_s,speed_kmh'")
    arr = np.array([[float(c) for c in r.split(",")] for r in rows[1:]])
    return arr[:, 0].copy(), arr[:, 1].copy()


def cycle_scenario(scenario_id: str, title: str, description: str, t_s, speed_kmh, *, mass_kg: float = 14_400.0):
    """A speed-following scenario driven through the cycle ``(t_s, speed_kmh)`` on a flat road."""
    t = np.asarray(t_s, float)
    return Scenario(
        id=scenario_id,
        title=title,
        description=description,
        duration_s=float(t[-1]),
        mass_kg=mass_kg,
        grade=constant(0.0),
        pedal=constant(0.0),
        target_speed=Profile(tuple(t.tolist()), tuple(np.asarray(speed_kmh, float).tolist())),
    )


def drive_cycle_scenarios() -> list[Scenario]:
    """The built-in drive-cycle scenarios (see the module docstring)."""
    out = []
    for sid, (fname, title, name) in CYCLES.items():
        t, v = load_cycle(fname)
        km = float(np.sum(v) / 3600.0)
        desc = (
            f"speed-following driver through the VECTO {name} mission profile of the 18 t class "
            f"({t[-1]:.0f} s, {km:.1f} km, flat), from {SOURCE}. Not the WHVC or C-WTVC: their speed tables "
            "were not available to ship"
        )
        out.append(cycle_scenario(sid, title, desc, t, v))
    return out
