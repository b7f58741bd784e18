"""The mass × peak-gradient sweep: parallel runs, the robustness map, the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.sim.scenarios import get_scenario
from backend.sim.simulation import simulate
from backend.sim.sweep import cli_main, sweep
from backend.tcu.defaults import paper_default_dataset

MASSES = tuple(float(m) for m in np.linspace(6800.0, 22000.0, 7))
GRADES = tuple(float(g) for g in range(11))


@pytest.fixture(scope="module")
def grid():
    # the robustness map, run in parallel on 2 worker processes
    return sweep(MASSES, GRADES, workers=2, seed=3)


def test_adaptive_never_hunts_on_the_grid_while_the_baseline_does(grid):
    assert grid.workers == 2 and len(grid.cells) == 2 * 7 * 11
    hunt_a = grid.grid("hunting_count", "adaptive")
    hunt_b = grid.grid("hunting_count", "baseline")
    assert hunt_a.shape == (7, 11)
    assert np.all(hunt_a == 0), [
        (c.mass_kg, c.peak_grade_deg, c.shifts)
        for c in grid.cells
        if c.strategy == "adaptive" and c.metrics["hunting_count"]
    ]
    assert hunt_b[-1, -1] >= 1  # 22 t on 10°: experiment 1


def test_the_paper_cell_climbs_faster_and_higher_with_adaptive(grid):
    a = grid.cell("adaptive", 22000.0, 10.0).metrics
    b = grid.cell("baseline", 22000.0, 10.0).metrics
    assert a["min_hill_speed_kmh"] > b["min_hill_speed_kmh"] + 5.0
    assert a["time_to_climb_s"] < b["time_to_climb_s"]
    assert a["hill_distance_m"] > b["hill_distance_m"]


def test_cells_equal_single_runs():
    res = sweep([14400.0], [7.0], strategies=("adaptive",), workers=0, seed=5)
    cell = res.cell("adaptive", 14400.0, 7.0)
    scn = get_scenario("hill-10deg").with_peak_grade(float(np.sin(np.radians(7.0))))
    single = simulate(scn, strategy="adaptive", mass_kg=14400.0, seed=5)
    assert cell.metrics["shift_count"] == single.metrics["shift_count"]
    assert cell.metrics["hunting_count"] == single.metrics["hunting_count"]
    assert cell.metrics["energy_kwh"] == single.metrics["energy_kwh"]
    steep = single.trace["grade_sin"] >= 0.5 * single.trace["grade_sin"].max()
    assert cell.metrics["min_hill_speed_kmh"] == pytest.approx(single.trace["speed_kmh"][steep].min(), abs=1e-3)
    assert cell.shifts == single.summary["shifts"]


def test_parallel_and_serial_sweeps_agree():
    kw = dict(masses_kg=[9000.0, 20000.0], peak_grades_deg=[0.0, 8.0], seed=2)
    par = sweep(**kw, workers=2)
    ser = sweep(**kw, workers=0)
    assert par.workers == 2 and ser.workers == 0
    assert [c.as_dict() for c in par.cells] == [c.as_dict() for c in ser.cells]


def test_flat_cells_have_no_hill_metrics(grid):
    m = grid.cell("baseline", 6800.0, 0.0).metrics
    assert m["min_hill_speed_kmh"] is None and m["time_to_climb_s"] is None and m["shift_count"] >= 2


def test_a_calibration_reaches_the_workers():
    ds = paper_default_dataset()
    fz = ds.fuzzy.model_copy(deep=True)
    fz.rules = [["VS"] * 3 for _ in range(3)]  # no offset anywhere: adaptive behaves like the baseline
    from backend.tcu.fuzzy import with_compiled_offset_map

    res = sweep([22000.0], [10.0], calibration=with_compiled_offset_map(ds.model_copy(update={"fuzzy": fz})), workers=2)
    assert res.cell("adaptive", 22000.0, 10.0).shifts == res.cell("baseline", 22000.0, 10.0).shifts


def test_cli_prints_the_table(capsys):
    assert cli_main(["--masses-kg", "22000", "--peak-grades-deg", "0,10", "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert "baseline" in out and "adaptive" in out and "hunt" in out and "t_climb" in out
    row = next(line for line in out.splitlines() if line.split()[:2] == ["22000", "10.0"])
    fields = row.replace("|", " ").split()
    # baseline: 4 shifts, 2 hunting; adaptive: 2 shifts, 0 hunting
    assert fields[2:4] == ["4", "2"] and fields[7:9] == ["2", "0"]
    assert "adaptive: hunting in 0 of 2 cells" in out


def test_cli_json_and_bad_arguments(capsys):
    assert (
        cli_main(
            [
                "--masses-kg",
                "6800",
                "--peak-grades-deg",
                "5",
                "--strategies",
                "adaptive",
                "--workers",
                "0",
                "--json",
                "--no-noise",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["strategies"] == ["adaptive"] and data["noise"] is False and len(data["cells"]) == 1
    assert cli_main(["--masses-kg", "abc"]) == 2
    assert cli_main(["--masses-kg", "500", "--workers", "0"]) == 2
    assert "masses_kg" in capsys.readouterr().err
    assert cli_main(["--strategies", "sporty", "--workers", "0"]) == 2
    assert cli_main(["--calibration", "/nonexistent.json"]) == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(masses_kg=[], peak_grades_deg=[1.0]), "masses_kg"),
        (dict(masses_kg=[500.0], peak_grades_deg=[1.0]), "masses_kg"),
        (dict(masses_kg=[8000.0], peak_grades_deg=[25.0]), "peak_grades_deg"),
        (dict(masses_kg=[8000.0], peak_grades_deg=[3.0, 3.0]), "peak_grades_deg"),
        (dict(masses_kg=[8000.0], peak_grades_deg=[3.0], strategies=("sporty",)), "strategies"),
        (dict(masses_kg=[8000.0], peak_grades_deg=[3.0], scenario="throttle-ramp"), "flat"),
        (dict(masses_kg=[8000.0], peak_grades_deg=[3.0], workers=-1), "workers"),
    ],
)
def test_bad_grids_are_rejected_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sweep(**kwargs)
