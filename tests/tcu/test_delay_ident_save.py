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


def test_the_grid_stage_finds_the_delay_by_every_drive_and_knows_it_to_the_grid():
    res = identify_torque_delay([measurements_from_trace(t) for t in _logs(0.03)], refine=False)
    assert res.delay_s == pytest.approx(0.03) and res.grid_delay_s == pytest.approx(0.03)
    assert res.per_log_delay_s == pytest.approx((0.03, 0.03, 0.03))
    # the drives agree: what is left is the 10 ms grid's resolution, uniform ±5 ms
    assert res.delay_std_s == pytest.approx(0.01 / np.sqrt(12.0), rel=1e-6)
    assert res.calibrated_delay_std_s == pytest.approx(0.02)
    assert res.nll_by_delay == {} and np.isnan(res.curvature_std_s)
    one = identify_torque_delay([measurements_from_trace(_logs(0.03)[0])], refine=False)
    assert one.delay_std_s > res.delay_std_s * 3, "a single drive cannot confirm itself"


@pytest.mark.parametrize(("true_s", "seed"), [(0.025, 0), (0.033, 2), (0.037, 1)])
def test_the_fine_stage_places_a_delay_between_the_grid_points(true_s, seed):
    """The grid finds 20 / 30 / 40 ms for 25 / 33 / 37 ms; the fine stage, from the curvature of the
    filter's likelihood, finds it within 2σ with a stated σ near 1 ms (bench/delay_resolution.py: 15
    cases within 1.4σ)."""
    logs = [measurements_from_trace(t) for t in _logs(true_s, seed=seed)]
    res = identify_torque_delay(logs)
    assert abs(res.grid_delay_s - true_s) >= 0.003 - 1e-9, "a case between the grid points"
    assert res.delay_std_s < 1.5e-3, res.as_dict()
    assert abs(res.delay_s - true_s) <= 2.0 * res.delay_std_s, res.as_dict()
    assert res.curvature_std_s <= res.delay_std_s + 1e-12
    # −2 ln L over the fine grid: zero at its minimum, rising to both sides
    nll = np.array(list(res.nll_by_delay.values()))
    assert nll.min() == 0.0 and nll[0] > 10.0 and nll[-1] > 10.0
    # one drive alone cannot confirm itself: a wider σ
    one = identify_torque_delay(logs[:1])
    assert one.delay_std_s > res.delay_std_s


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
    assert body["delay_s"] == pytest.approx(0.05, abs=2.0 * body["delay_std_s"])
    assert body["grid_delay_s"] == pytest.approx(0.05) and body["delay_std_s"] < 0.0015
    assert len(body["per_log_delay_s"]) == 3 and body["nll_by_delay"]
    assert "saved as truck version 2" in out.err
    with Session(engine) as s:
        (v1, v2) = list_versions(s, "truck")
        ds = get_dataset(s, "truck", 2)
    assert (v2.parent, v2.author) == (1, "eve")
    assert f"{body['delay_s'] * 1000:.1f} ms ± {body['delay_std_s'] * 1000:.1f} ms" in v2.message
    assert ds.parameters["MEST_TorqueDelay_s"].values == pytest.approx(body["delay_s"], abs=1e-6)
    assert ds.parameters["MEST_TorqueDelayStd_s"].values == pytest.approx(body["delay_std_s"])
    # an unknown calibration: a readable failure and nothing written
    assert main(["delay", *paths, "--save", "lorry", "--db", url]) == 1
    assert "could not save" in capsys.readouterr().err
    with Session(engine) as s:
        assert [v.number for v in list_versions(s, "truck")] == [1, 2]
    engine.dispose()


def test_a_pedal_drive_alone_is_not_drawn_to_the_grid_point():
    """``estimator-hill`` alone, 25 ms: the fine stage sums the same samples for every candidate. When
    each candidate counted its own moving samples, the set changed by one sample per launch and stop
    where the delay crossed 20 ms, −2 ln L jumped by a sample's ln S there, and the minimum fell on
    the grid point (20.2 ms)."""
    tr = simulate("estimator-hill", seed=0, sensors=DEFAULT_SENSORS._replace(torque_delay_s=0.025)).trace
    res = identify_torque_delay([measurements_from_trace(tr)])
    assert abs(res.delay_s - 0.025) <= 2.0 * res.delay_std_s, res.as_dict()
    assert abs(res.delay_s - 0.020) > 0.002, res.as_dict()
    # falling to one minimum and rising after it (the jump made 20 → 21 ms rise by 6.3, then fall)
    slope_sign = np.sign(np.diff(list(res.nll_by_delay.values())))
    assert np.count_nonzero(np.diff(slope_sign[slope_sign != 0])) == 1, res.nll_by_delay
