"""``shiftcal delay``: the torque delay identified with its 1σ, and stored in the calibration
(issue 10, item 6: "finds it and reports it in the calibration")."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sqlmodel import Session

from backend.cli import main
from backend.sim import simulate
from backend.tcu.defaults import paper_default_dataset
from backend.tcu.delay_ident import identify_torque_delay
from backend.tcu.measurement import measurements_from_trace
from backend.truck.sensors import DEFAULT_SENSORS
from calib_store.store import create_calibration, get_dataset, init_db, list_versions, make_engine

DRIVES = ("stop-and-go", "estimator-hill", "estimator-flat")


def _logs(delay_s, seed=1):
    sens = DEFAULT_SENSORS._replace(torque_delay_s=delay_s)
    return [simulate(s, seed=seed, sensors=sens).trace for s in DRIVES]


def test_the_delay_is_found_by_every_drive_and_known_to_the_grid():
    res = identify_torque_delay([measurements_from_trace(t) for t in _logs(0.03)])
    assert res.delay_s == pytest.approx(0.03)
    assert res.per_log_delay_s == pytest.approx((0.03, 0.03, 0.03))
    # the drives agree: what is left is the 10 ms grid's resolution, uniform ±5 ms
    assert res.delay_std_s == pytest.approx(0.01 / np.sqrt(12.0), rel=1e-6)
    assert res.calibrated_delay_std_s == pytest.approx(0.02)
    one = identify_torque_delay([measurements_from_trace(_logs(0.03)[0])])
    assert one.delay_std_s > res.delay_std_s * 3, "a single drive cannot confirm itself"


def _write_csv(path, trace):
    cols = ["speed_meas_kmh", "torque_meas_nm", "gear", "shift_phase", "pedal_pct", "brake_pct"]
    if "brake_pressure_bar" in trace:
        cols.append("brake_pressure_bar")
    data = np.column_stack([trace[c] for c in cols])
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.6g")


def test_shiftcal_delay_save_stores_the_delay_and_its_sigma(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'cal.sqlite3'}"
    engine = make_engine(url)
    init_db(engine)
    with Session(engine) as s:
        create_calibration(s, "truck", author="test", dataset=paper_default_dataset())
    paths = []
    for i, tr in enumerate(_logs(0.05)):
        p = tmp_path / f"drive{i}.csv"
        _write_csv(p, tr)
        paths += ["--trace", str(p)]
    assert main(["delay", *paths, "--json", "--save", "truck", "--db", url, "--author", "eve"]) == 0
    out = capsys.readouterr()
    body = json.loads(out.out)
    assert body["delay_s"] == pytest.approx(0.05) and body["per_log_delay_s"] == pytest.approx([0.05] * 3)
    assert "saved as truck version 2" in out.err
    with Session(engine) as s:
        (v1, v2) = list_versions(s, "truck")
        ds = get_dataset(s, "truck", 2)
    assert (v2.parent, v2.author) == (1, "eve") and "50 ms ± 2.9 ms" in v2.message
    assert ds.parameters["MEST_TorqueDelay_s"].values == pytest.approx(0.05)
    assert ds.parameters["MEST_TorqueDelayStd_s"].values == pytest.approx(body["delay_std_s"])
    # an unknown calibration: a readable failure and nothing written
    assert main(["delay", *paths, "--save", "lorry", "--db", url]) == 1
    assert "could not save" in capsys.readouterr().err
    with Session(engine) as s:
        assert [v.number for v in list_versions(s, "truck")] == [1, 2]
    engine.dispose()
