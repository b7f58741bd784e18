"""``shiftcal autocal --save``: the numeric core returns the tables, the command stores them."""

from __future__ import annotations

import numpy as np
from sqlmodel import Session

from backend.cli import main
from backend.sim import autocal as A
from backend.tcu.defaults import paper_default_dataset
from calib_store.store import create_calibration, get_dataset, init_db, list_versions, make_engine

TINY = ["--masses", "9000,18000", "--grades", "0.08", "--pedals", "80"]


def _store(tmp_path):
    url = f"sqlite:///{tmp_path / 'cal.sqlite3'}"
    engine = make_engine(url)
    init_db(engine)
    with Session(engine) as s:
        create_calibration(s, "truck", author="test", dataset=paper_default_dataset())
    return url, engine


def test_shiftcal_autocal_save_stores_a_new_version(tmp_path, capsys):
    url, engine = _store(tmp_path)
    assert main(["autocal", *TINY, "--save", "truck", "--db", url, "--author", "eve"]) == 0
    assert "saved as truck version 2" in capsys.readouterr().out
    with Session(engine) as s:
        (v1, v2) = list_versions(s, "truck")
        ds = get_dataset(s, "truck", 2)
    assert (v2.number, v2.parent, v2.author) == (2, 1, "eve") and v2.message.startswith("autocal: gradient tables")
    # the stored tables are the ones the fit returns for the same sweep (the sweep is deterministic per seed)
    fit = A.autocal(A.SweepSpec(masses_kg=(9000.0, 18000.0), grades_sin=(0.08,), pedals_pct=(80.0,)))
    np.testing.assert_allclose(ds.parameters["GEST_GradeTable_sin"].values, fit.grade_sin)
    np.testing.assert_allclose(ds.parameters["GEST_DaccComp_mps2"].values, fit.comp_mps2)
    engine.dispose()


def test_save_to_an_unknown_calibration_fails_readably_and_writes_nothing(tmp_path, capsys):
    url, engine = _store(tmp_path)
    assert main(["autocal", *TINY, "--save", "lorry", "--db", url]) == 1
    err = capsys.readouterr().err
    assert "could not save" in err and "lorry" in err
    with Session(engine) as s:
        assert [v.number for v in list_versions(s, "truck")] == [1]
    engine.dispose()


def test_the_core_alone_refuses_save_before_fitting(capsys):
    """``backend.sim.autocal.cli_main`` has no store: ``--save`` is refused at once (exit 2), nothing is fitted."""
    assert A.cli_main([*TINY, "--save", "truck"]) == 2
    assert "--save needs the calibration store" in capsys.readouterr().err
