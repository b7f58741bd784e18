"""Automatic calibration of the gradient tables (issue 3)."""

import numpy as np
import pytest

from backend.sim import autocal as A
from backend.tcu.calibration import default_calibration
from backend.tcu.grade_estimator import _interp1, interp_map

SMALL = A.SweepSpec(
    masses_kg=(6800.0, 14400.0, 22000.0), grades_sin=(0.05, 0.12), pedals_pct=(70.0, 100.0), duration_s=25.0
)


@pytest.fixture(scope="module")
def result():
    return A.autocal(SMALL)


def test_basis_matches_the_tcu_interpolation():
    """The least-squares design uses exactly the interpolation the TCU runs."""
    e = default_calibration().estimator
    rng = np.random.default_rng(0)
    z = rng.normal(size=(e.comp_acc0_mps2.size, e.comp_mass_kg.size))
    m = rng.uniform(5000, 24000, 200)
    a0 = rng.uniform(-2, 10, 200)
    B = A.map_basis(m, a0, e.comp_mass_kg, e.comp_acc0_mps2)
    ref = [interp_map(mi, ai, e.comp_mass_kg, e.comp_acc0_mps2, z) for mi, ai in zip(m, a0, strict=True)]
    np.testing.assert_allclose(B @ z.ravel(), ref, atol=1e-12)
    y = rng.normal(size=e.grade_dacc_mps2.size)
    x = rng.uniform(-4, 5, 200)
    Bc = A.curve_basis(x, e.grade_dacc_mps2)
    np.testing.assert_allclose(Bc @ y, [_interp1(xi, e.grade_dacc_mps2, y) for xi in x], atol=1e-12)


def test_fit_returns_calibration_tables_and_a_report(result):
    names = {p.name for p in result.parameters}
    assert names == {"GEST_DaccComp_mps2", "GEST_GradeTable_sin"}
    comp = next(p for p in result.parameters if p.kind == "map")
    assert np.asarray(comp.values).shape == (len(comp.y), len(comp.x))
    rep = result.report
    assert rep["runs"] >= 10 and rep["samples_grade"] > 1000
    cells = rep["compensation_cells"]
    assert np.asarray(cells["coverage"]).shape == (len(comp.y), len(comp.x))
    assert len(rep["grade_cells"]["rms_residual_sin"]) == len(result.grade_sin)
    # physics: no extra mass, no compensation; the gradient curve is ≈ Δa/g near the origin
    assert np.max(np.abs(result.comp_mps2[:, 0])) < 0.05
    d = np.asarray(rep["grade_cells"]["dacc_axis_mps2"])
    i = int(np.argmin(np.abs(d - 1.0)))
    assert abs(result.grade_sin[i] - 1.0 / 9.81) < 0.01


def test_fitted_tables_reproduce_the_gradient_on_an_unseen_run(result):
    """estimator-hill (ramped, not constant) at a mass outside the sweep, another seed."""
    v = A.validate_tables(result, default_calibration(), mass_kg=11000.0, seed=77)
    assert v["max_abs_error_sin"] < 0.02
    assert v["rms_error_sin"] < 0.008


def test_fit_recovers_tables_from_a_degraded_start():
    """Starting from a wrong gradient curve in the calibration, the fit restores the physics."""
    cal = default_calibration()
    bad = cal._replace(estimator=cal.estimator._replace(grade_sin=cal.estimator.grade_sin * 0.5))
    r = A.autocal(
        A.SweepSpec(masses_kg=(9000.0, 18000.0), grades_sin=(0.08,), pedals_pct=(80.0,), duration_s=20.0),
        calibration=bad,
        validate=False,
    )
    d = np.asarray(r.report["grade_cells"]["dacc_axis_mps2"])
    i = int(np.argmin(np.abs(d - 0.5)))
    assert abs(r.grade_sin[i] - 0.5 / 9.81) < 0.01


def test_bad_sweep_is_rejected_naming_the_field():
    with pytest.raises(ValueError, match="masses_kg"):
        A.autocal(A.SweepSpec(masses_kg=(500.0,)))
    assert A.cli_main(["--masses", "abc"]) == 2


def test_save_as_new_calibration_version(result, tmp_path):
    from sqlmodel import Session

    from backend.tcu.defaults import paper_default_dataset
    from calib_store.store import create_calibration, get_dataset, init_db, make_engine

    url = f"sqlite:///{tmp_path / 'cal.sqlite3'}"
    engine = make_engine(url)
    init_db(engine)
    with Session(engine) as s:
        create_calibration(s, "truck", author="test", dataset=paper_default_dataset())
    from backend.services.autocal import save_version  # the numeric core itself does not write the store

    info = save_version(result, "truck", database_url=url, author="test")
    assert info.number == 2
    with Session(engine) as s:
        ds = get_dataset(s, "truck", 2)
    np.testing.assert_allclose(ds.parameters["GEST_GradeTable_sin"].values, result.grade_sin)
    np.testing.assert_allclose(ds.parameters["GEST_DaccComp_mps2"].values, result.comp_mps2)
