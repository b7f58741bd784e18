"""Helpers of the calibration-store tests: a small but complete dataset, a derive hook, reference paths.

(A uniquely named module, so that tests elsewhere can import it: ``conftest`` names clash.)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from calib_store.model import Dataset, FuzzySet, FuzzySystem, FuzzyVariable, Parameter

#: third-party reference files (ASAM DTD, sample DCM/CDFX) live in ``../shared`` beside the repository,
#: not in it (a fresh clone has none); ``SHIFTCAL_SHARED_DIR`` points elsewhere (e.g. at an empty folder,
#: to check the skips).  The project's own fixtures (``fixtures/``, written here) cover the same features.
SHARED = Path(os.environ.get("SHIFTCAL_SHARED_DIR") or Path(__file__).resolve().parents[2].parent / "shared")
REFERENCE = SHARED / "reference"
SAMPLES = REFERENCE / "samples"
#: files written for ShiftCal's tests: every DCM 2.0 block type, every CDF 2.0/2.1 instance category
FIXTURES = Path(__file__).resolve().parent / "fixtures"
EVERY_BLOCK_DCM = FIXTURES / "every_block.dcm"
EVERY_CATEGORY_CDFX = FIXTURES / "every_category.cdfx"
#: the ASAM CDF 2.0.0 DTD (copyright ASAM e.V., all rights reserved) is not shipped with ShiftCal; the one
#: package found carrying a copy (asamint 0.2.2: a GPL source distribution that builds pyxcp and pulls in a
#: dozen more packages) is no dependency of the tests, so the checks against the DTD need ../shared
ASAM_DTD = "cdf_v2.0.0.sl.dtd"


def reference_file(relative: str) -> Path:
    """The path of a third-party file under ``shared/reference``; skips the calling test when it is absent."""
    path = REFERENCE / relative
    if not path.is_file():
        pytest.skip(
            f"third-party file {relative} not found in {REFERENCE} (shared/ is not part of the "
            "repository; set SHIFTCAL_SHARED_DIR to the folder that holds reference/)"
        )
    return path


def assert_valid_cdfx(content: bytes) -> None:
    """``content`` validates against the ASAM CDF 2.0 DTD; skips the calling test when the DTD is absent.

    Call it last in a test, so that everything else the test checks runs on a fresh clone too.
    """
    from lxml import etree

    dtd = etree.DTD(str(reference_file(ASAM_DTD)))
    doc = etree.fromstring(content, etree.XMLParser(load_dtd=False, no_network=True, resolve_entities=False))
    assert dtd.validate(doc), dtd.error_log.filter_from_errors()


PEDAL = [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]


def _curve(name, values, desc, x=PEDAL):
    return Parameter(
        name=name,
        kind="curve",
        x=list(x),
        values=list(values),
        unit="km/h",
        unit_x="%",
        x_label="pedal",
        group="ShiftSchedule",
        description=desc,
        min=0.0,
        max=120.0,
    )


def small_fuzzy() -> FuzzySystem:
    """The paper's fuzzy system (section 4): mass S/M/B, gradient S/M/B, offset VS..VB, Table 2 rules."""
    mass = FuzzyVariable(
        name="mass",
        unit="kg",
        universe=(6800.0, 22000.0),
        sets=[
            FuzzySet(name="S", a=6800.0, b=6800.0, c=14400.0),
            FuzzySet(name="M", a=6800.0, b=14400.0, c=22000.0),
            FuzzySet(name="B", a=14400.0, b=22000.0, c=22000.0),
        ],
    )
    grade = FuzzyVariable(
        name="grade",
        unit="sin",
        universe=(0.0, 0.2),
        sets=[
            FuzzySet(name="S", a=0.0, b=0.0, c=0.1),
            FuzzySet(name="M", a=0.0, b=0.1, c=0.2),
            FuzzySet(name="B", a=0.1, b=0.2, c=0.2),
        ],
    )
    offset = FuzzyVariable(
        name="offset",
        unit="km/h",
        universe=(0.0, 10.0),
        sets=[
            FuzzySet(name=n, a=max(0.0, c - 2.5), b=c, c=min(10.0, c + 2.5))
            for n, c in zip(["VS", "S", "M", "B", "VB"], [0.0, 2.5, 5.0, 7.5, 10.0], strict=True)
        ],
    )
    rules = [["VS", "S", "M"], ["S", "M", "B"], ["M", "B", "VB"]]
    return FuzzySystem(mass=mass, grade=grade, offset=offset, rules=rules, output_resolution=0.05)


def peak_offset_map(ds: Dataset) -> Dataset:
    """A simple, deterministic derive hook for the tests: the offset map holds, at each (mass, grade)
    grid point, the peak of the offset set fired by the strongest mass and gradient sets."""
    fz = ds.fuzzy
    masses = list(np.linspace(*fz.mass.universe, 4))
    grades = list(np.linspace(*fz.grade.universe, 3))

    def strongest(var, v):
        mu = [
            0.0
            if s.c == s.a
            else max(
                0.0,
                min(
                    (v - s.a) / ((s.b - s.a) or 1e-12) if v < s.b else 1.0,
                    (s.c - v) / ((s.c - s.b) or 1e-12) if v > s.b else 1.0,
                ),
            )
            for s in var.sets
        ]
        return int(np.argmax(mu))

    peaks = {s.name: s.b for s in fz.offset.sets}
    rows = [[float(peaks[fz.rules[strongest(fz.grade, g)][strongest(fz.mass, m)]]) for m in masses] for g in grades]
    params = dict(ds.parameters)
    params["FZY_OffsetMap"] = Parameter(
        name="FZY_OffsetMap",
        kind="map",
        x=[float(m) for m in masses],
        y=[float(g) for g in grades],
        values=rows,
        unit="km/h",
        unit_x="kg",
        unit_y="sin",
        x_label="mass",
        y_label="gradient",
        group="FuzzyOffset",
        description="compiled shift-point offset",
        derived=True,
    )
    return ds.model_copy(update={"parameters": params})


def small_dataset() -> Dataset:
    """Shift schedule, a scalar, an array, a 2-D array, an estimator map and the fuzzy system."""
    params = [
        _curve("SHFT_Up12_kmh", [12.0, 15.0, 19.0, 24.0, 28.0, 31.0], "upshift 1->2 speed"),
        _curve("SHFT_Up23_kmh", [30.0, 35.0, 41.0, 48.0, 55.0, 60.0], "upshift 2->3 speed"),
        _curve("SHFT_Dn21_kmh", [6.0, 8.0, 11.0, 15.0, 18.0, 21.0], "downshift 2->1 speed"),
        _curve("SHFT_Dn32_kmh", [20.0, 24.0, 29.0, 35.0, 41.0, 45.0], "downshift 3->2 speed"),
        Parameter(
            name="VEH_Mass0_kg",
            kind="scalar",
            values=6800.0,
            unit="kg",
            group="Vehicle",
            description="unloaded mass",
            min=1000.0,
            max=40000.0,
        ),
        Parameter(
            name="AMT_ShiftTime_s",
            kind="array",
            values=[0.4, 0.35, 0.5],
            unit="s",
            group="AMT",
            description="shift phase durations: 1-2, 2-3, 3-2",
            min=0.0,
            max=5.0,
        ),
        Parameter(
            name="EST_Block2D",
            kind="array",
            values=[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            unit="-",
            group="Estimator",
            description="a 2-D block",
        ),
        Parameter(
            name="EST_GradeComp_sin",
            kind="map",
            x=[6800.0, 14400.0, 22000.0],
            y=[-1.0, 0.0, 1.0, 2.0],
            values=[[-0.1, -0.08, -0.06], [0.0, 0.0, 0.0], [0.1, 0.08, 0.06], [0.2, 0.16, 0.12]],
            unit="sin",
            unit_x="kg",
            unit_y="m/s^2",
            x_label="mass",
            y_label="delta acceleration",
            group="Estimator",
            description="gradient from compensated delta a",
            min=-0.3,
            max=0.3,
        ),
    ]
    ds = Dataset(parameters={p.name: p for p in params}, fuzzy=small_fuzzy())
    return peak_offset_map(ds)
