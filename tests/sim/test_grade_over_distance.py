"""The road's gradient over the distance travelled (``Scenario.grade_over_distance``): the plant reads it at
the truck's true position each step, so a crawling, standing or rolling-back truck sees the road where it
is. (That the scenarios over time were left bit-identical by it was checked at the merge with
``bench/trace_identity.py --against REV``.)"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from backend.sim import DistanceProfile, Scenario, get_scenario, simulate
from backend.sim.hill_scaling import scaled_scenario
from backend.sim.scenarios import MAX_GRADE_SIN

REPO = Path(__file__).resolve().parents[2]


def _ramp_road(x0_m=40.0, x1_m=50.0, sin_a=0.05):
    """Flat until ``x0_m``, rising linearly to ``sin_a`` at ``x1_m``, then held."""
    return (0.0, x0_m, x1_m), (0.0, 0.0, sin_a)


def _pedal_scenario(mass_kg, road=None, grade_t_s=None, grade_sin=None, duration_s=40.0):
    kw = {"grade_x_m": road[0], "grade_sin": road[1]} if road is not None else {}
    if grade_t_s is not None:
        kw = {"grade_t_s": grade_t_s, "grade_sin": grade_sin}
    return Scenario.custom(
        duration_s=duration_s, mass_kg=mass_kg, pedal_t_s=(0.0, 1.0, 6.0), pedal_pct=(0.0, 20.0, 60.0), **kw
    )


# ------------------------------------------------------------------------------------------- input checks


@pytest.mark.parametrize(
    ("x_m", "sin_a", "words"),
    [
        ((0.0, 10.0, 10.0), (0.0, 0.0, 0.05), ("grade_over_distance", "increase strictly", "point 2")),
        ((0.0, 20.0, 10.0), (0.0, 0.0, 0.05), ("grade_over_distance", "increase strictly", "point 2")),
        ((0.0, float("nan")), (0.0, 0.05), ("grade_over_distance", "x_m", "point 1", "finite")),
        ((0.0, 10.0), (0.0, float("inf")), ("grade_over_distance", "value", "point 1", "finite")),
        ((0.0, 10.0, 20.0), (0.0, 0.36, 0.0), ("grade_over_distance", "0.36", "point 1", "above 0.35")),
        ((0.0, 10.0), (-0.4, 0.0), ("grade_over_distance", "point 0", "below -0.35")),
        ((0.0, 10.0), (0.0,), ("grade_over_distance", "2 distance points but 1 values")),
        ((), (), ("grade_over_distance", "at least one breakpoint")),
        ((0.0, 3e5), (0.0, 0.0), ("grade_over_distance", "point 1", "beyond")),
    ],
)
def test_bad_roads_are_refused_naming_the_field_and_the_point(x_m, sin_a, words):
    with pytest.raises(ValueError) as err:
        Scenario.custom(duration_s=10.0, mass_kg=10_000.0, grade_x_m=x_m, grade_sin=sin_a)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_the_gradient_is_given_over_time_or_over_distance_not_both():
    with pytest.raises(ValueError, match="grade_over_distance.*not both"):
        Scenario.custom(duration_s=10.0, mass_kg=10_000.0, grade_t_s=(0.0,), grade_x_m=(0.0,), grade_sin=(0.0,))
    with pytest.raises(ValueError, match="grade: needs"):
        Scenario.custom(duration_s=10.0, mass_kg=10_000.0, grade_sin=(0.0,))
    with pytest.raises(ValueError, match="grade: needs"):
        Scenario.custom(duration_s=10.0, mass_kg=10_000.0, grade_x_m=(0.0,))
    hill = get_scenario("hill-10deg")
    with pytest.raises(ValueError, match="grade_over_distance.*over time.*over distance"):
        Scenario(**{**hill.__dict__, "grade_over_distance": DistanceProfile((0.0,), (0.02,))})
    # a bare DistanceProfile (not through .of) is still held to the |sin α| limit
    with pytest.raises(ValueError, match=r"grade_over_distance: \|sin α\|.*0.5 at point 1"):
        Scenario(**{**get_scenario("depot-ramp").__dict__, "grade_over_distance": DistanceProfile((0, 1), (0, 0.5))})
    # replacing the road either way leaves exactly one in effect
    road = hill.with_grade_over_distance((0.0, 30.0), (0.0, 0.1))
    assert road.grade_over == "distance" and not any(road.grade.values)
    back = road.with_grade_over_time((0.0, 5.0), (0.0, 0.1))
    assert back.grade_over == "time" and back.grade_over_distance is None and back.grade.values == (0.0, 0.1)


def test_peak_scaling_of_a_sweep_scales_the_road_in_effect():
    ramp = get_scenario("depot-ramp")
    steep = ramp.with_peak_grade(0.12)
    assert steep.grade_over == "distance" and steep.grade_over_distance.x_m == ramp.grade_over_distance.x_m
    assert max(steep.grade_over_distance.values) == pytest.approx(0.12, abs=1e-12)
    assert not any(steep.grade.values)
    five = scaled_scenario(ramp, 5.0)
    assert max(five.grade_over_distance.values) == pytest.approx(np.sin(np.radians(5.0)), abs=1e-12)
    r = simulate(five, seed=0, noise=False)
    assert r.trace["grade_sin"].max() == pytest.approx(np.sin(np.radians(5.0)), abs=1e-12)


# --------------------------------------------------------------------------------------------- physics


@pytest.mark.parametrize("mass_kg", [8_000.0, 22_000.0])
def test_a_truck_driving_into_a_ramp_meets_it_at_its_distance_not_at_a_time(mass_kg):
    road = _ramp_road(40.0, 50.0, 0.05)
    tr = simulate(_pedal_scenario(mass_kg, road=road), seed=3).trace
    x, g = tr["distance_m"], tr["grade_sin"]
    # the gradient the truck sees is the road at the truck's position, every step
    np.testing.assert_allclose(g, np.interp(x, road[0], road[1]), rtol=0, atol=1e-15)
    first = int(np.argmax(g > 0.0))
    assert g[first - 1] == 0.0 and x[first - 1] <= 40.0 < x[first]
    assert x[first] - 40.0 < tr["speed_kmh"][first] / 3.6 * 0.01 + 1e-9  # within one step's travel
    assert g.max() == pytest.approx(0.05, abs=1e-15) and x[np.argmax(g >= 0.05)] >= 50.0


def test_the_ramp_starts_at_the_same_place_for_a_light_and_a_heavy_truck_and_at_different_times():
    road = _ramp_road(40.0, 50.0, 0.05)
    starts = {}
    for m in (8_000.0, 22_000.0):
        tr = simulate(_pedal_scenario(m, road=road), seed=0).trace
        k = int(np.argmax(tr["grade_sin"] > 0.0))
        starts[m] = (tr["t_s"][k], tr["distance_m"][k])
    (t_light, x_light), (t_heavy, x_heavy) = starts[8_000.0], starts[22_000.0]
    assert abs(x_light - 40.0) < 0.1 and abs(x_heavy - 40.0) < 0.1
    assert t_heavy > t_light + 1.0  # the heavy truck gets there later; a time profile would not know


def test_a_standing_truck_sees_no_change_of_gradient():
    """Driven 0→15 km/h, stopped halfway up a ramp and held there 25 s: the road under it stays put. The
    same road given over time keeps rising under the standing truck."""
    road = (0.0, 30.0, 130.0), (0.0, 0.0, 0.08)
    drive = {
        "duration_s": 60.0,
        "mass_kg": 14_400.0,
        "target_t_s": (0.0, 2.0, 10.0, 16.0, 22.0),
        "target_speed_kmh": (0.0, 0.0, 15.0, 15.0, 0.0),
    }
    tr = simulate(Scenario.custom(grade_x_m=road[0], grade_sin=road[1], **drive), seed=1).trace
    t, v, x, g = tr["t_s"], tr["speed_kmh"], tr["distance_m"], tr["grade_sin"]
    standing = (t > 30.0) & (t < 59.0)
    assert np.all(v[standing] == 0.0), "the truck is held at a stop"
    x_stop = x[standing][0]
    assert 30.0 < x_stop < 130.0, "it stops on the ramp"
    assert np.ptp(g[standing]) == 0.0 and np.ptp(x[standing]) == 0.0
    assert g[standing][0] == pytest.approx(np.interp(x_stop, *road), abs=1e-15)
    assert g[standing][0] > 0.0
    # the time profile that matched it while driving keeps changing while it stands
    t_mid = t[(x > 30.0) & (x < 130.0)]
    over_time = Scenario.custom(grade_t_s=(0.0, t_mid[0], t_mid[0] + 40.0), grade_sin=(0.0, 0.0, 0.08), **drive)
    g_time = simulate(over_time, seed=1).trace["grade_sin"]
    assert np.ptp(g_time[standing]) > 0.02


def test_a_truck_rolling_back_sees_the_road_behind_it():
    """Standing on 10 % with no pedal and no brake, the truck rolls back down the ramp onto the flat behind
    the start, and the gradient it sees follows it there (negative positions included)."""
    road = (-60.0, -20.0, 0.0, 100.0), (0.0, 0.0, 0.1, 0.1)
    scn = Scenario.custom(duration_s=30.0, mass_kg=14_400.0, grade_x_m=road[0], grade_sin=road[1])
    tr = simulate(scn, seed=0, noise=False).trace
    x, g, v = tr["distance_m"], tr["grade_sin"], tr["speed_kmh"]
    assert v.min() < -5.0 and x.min() < -25.0, "it rolls back past the foot of the ramp"
    np.testing.assert_allclose(g, np.interp(x, *road), rtol=0, atol=1e-15)
    assert g[0] == 0.1 and g[np.argmin(x)] == 0.0
    on_the_ramp = (x < -1.0) & (x > -19.0)
    assert np.all((g[on_the_ramp] > 0.0) & (g[on_the_ramp] < 0.1))


def test_at_a_constant_speed_the_road_over_distance_is_the_time_profile_at_x_over_v():
    """Cruising at 36 km/h (held by the driver), a gentle ramp over distance and the same ramp over time
    t = t0 + (x - x0)/v give the same run within the driver's speed error."""
    v_mps = 10.0
    x0, x1, sin_a = 400.0, 500.0, 0.01  # 100 m of ramp to 1 %, met well after the truck settles at 36 km/h
    drive = {
        "duration_s": 100.0,
        "mass_kg": 14_400.0,
        "target_t_s": (0.0, 2.0, 20.0),
        "target_speed_kmh": (0.0, 0.0, 36.0),
    }
    a = simulate(Scenario.custom(grade_x_m=(0.0, x0, x1), grade_sin=(0.0, 0.0, sin_a), **drive), seed=2).trace
    # when the truck passes 300 m (on the flat, at 36 km/h) gives the time the constant-speed map starts from
    k = int(np.argmax(a["distance_m"] >= 300.0))
    assert abs(a["speed_kmh"][k] - 36.0) < 0.3
    t_at = lambda x: a["t_s"][k] + (x - a["distance_m"][k]) / v_mps  # noqa: E731
    b = simulate(Scenario.custom(grade_t_s=(0.0, t_at(x0), t_at(x1)), grade_sin=(0.0, 0.0, sin_a), **drive), seed=2)
    b = b.trace
    assert np.all(np.abs(a["speed_kmh"] - 36.0)[k:] < 0.5)
    np.testing.assert_allclose(a["grade_sin"], b["grade_sin"], atol=1e-4)
    np.testing.assert_allclose(a["speed_kmh"], b["speed_kmh"], atol=0.01)
    np.testing.assert_allclose(a["distance_m"], b["distance_m"], atol=0.01)
    np.testing.assert_allclose(a["motor_torque_nm"], b["motor_torque_nm"], atol=5.0)


def test_the_road_along_the_trucks_own_path_as_a_time_profile_gives_the_identical_run():
    """The road over distance is exactly what a time profile gives when its breakpoints follow the truck's
    own path (x(t) of the run): the inputs per step are the same numbers, so is the whole trace."""
    road = (0.0, 15.0, 25.0, 60.0, 80.0), (0.0, 0.0, 0.06, 0.06, 0.0)
    scn = _pedal_scenario(18_000.0, road=road, duration_s=30.0)
    a = simulate(scn, seed=5).trace
    t_s = a["t_s"]
    b = simulate(_pedal_scenario(18_000.0, grade_t_s=t_s, grade_sin=a["grade_sin"], duration_s=30.0), seed=5).trace
    for col in ("speed_kmh", "distance_m", "grade_sin", "gear", "motor_torque_nm", "mass_est_kg", "soc"):
        np.testing.assert_array_equal(a[col], b[col], err_msg=col)


def test_energy_on_a_road_over_distance_is_the_height_climbed():
    """The potential energy of the run is m·g·h with h the road's height at the end (∫ sin α dx)."""
    r = simulate("depot-ramp", strategy="adaptive", seed=0)
    road = get_scenario("depot-ramp").grade_over_distance
    x_end = r.trace["distance_m"][-1] + r.trace["speed_kmh"][-1] / 3.6 * 0.01
    xs = np.linspace(0.0, x_end, 200_001)
    height = float(np.trapezoid(road.sample(xs), xs))
    assert r.energy_j["potential_j"] == pytest.approx(22_000.0 * 9.81 * height, rel=2e-3)


def test_depot_ramp_leaves_the_depot_and_climbs_at_its_distances():
    scn = get_scenario("depot-ramp")
    assert scn.grade_over == "distance" and "over distance" in scn.title
    assert "distance" in scn.description
    assert max(abs(v) for v in scn.road_grade.values) <= MAX_GRADE_SIN
    tr = simulate(scn, strategy="adaptive", seed=0).trace
    x, g, v = tr["distance_m"], tr["grade_sin"], tr["speed_kmh"]
    assert np.all(g[x <= 15.0] == 0.0) and np.all(g[x >= 25.0] == pytest.approx(0.0599))
    ramp = (x > 15.0) & (x < 25.0)
    np.testing.assert_allclose(g[ramp], 0.0599 * (x[ramp] - 15.0) / 10.0, atol=1e-12)
    assert abs(np.mean(v[tr["t_s"] > 30.0]) - 20.0) < 1.0, "the driver holds 20 km/h up the 6 % climb"


# ------------------------------------------------------------------------------------------------- CLI


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args], capture_output=True, text=True, timeout=180, cwd=cwd
    )


def test_cli_puts_a_built_in_drive_on_a_road_over_distance(tmp_path):
    trace = tmp_path / "road.csv"
    p = _cli(
        "simulate", "--scenario", "stop-and-go", "--grade-over-distance", "0:0,15:0,25:0.06", "--json", "--trace",
        str(trace),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["grade_over_distance"] == {"x_m": [0.0, 15.0, 25.0], "grade_sin": [0.0, 0.0, 0.06]}
    data = np.genfromtxt(trace, delimiter=",", names=True)
    np.testing.assert_allclose(data["grade_sin"], np.interp(data["distance_m"], [0, 15, 25], [0, 0, 0.06]), atol=1e-6)
    assert data["grade_sin"].max() == pytest.approx(0.06)


def test_cli_runs_a_scenario_file_as_the_api_takes_it(tmp_path):
    body = {
        "duration_s": 30,
        "mass_kg": 22000,
        "grade_over_distance": {"x_m": [0, 15, 25], "grade_sin": [0, 0, 0.0599]},
        "target_speed": {"t_s": [0, 2, 14], "speed_kmh": [0, 0, 20]},
    }
    f = tmp_path / "ramp.json"
    f.write_text(json.dumps(body))
    p = _cli("simulate", "--scenario-file", str(f), "--json", "--seed", "0")
    assert p.returncode == 0, p.stderr
    direct = simulate(
        Scenario.custom(
            duration_s=30, mass_kg=22000, grade_x_m=[0, 15, 25], grade_sin=[0, 0, 0.0599],
            target_t_s=[0, 2, 14], target_speed_kmh=[0, 0, 20],
        ),
        seed=0,
    )  # fmt: skip
    assert json.loads(p.stdout)["shifts"] == direct.summary["shifts"]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--scenario", "hill-10deg", "--grade-over-distance", "0:0,20:0.05,20:0.1"), ("point 2", "increase")),
        (("--scenario", "hill-10deg", "--grade-over-distance", "0:0,20:steep"), ("point 1", "X_M:SIN_A")),
        (("--scenario", "hill-10deg", "--grade-over-distance", "0:0,20:0.5"), ("point 1", "above 0.35")),
        (("--scenario", "hill-10deg", "--grade-over-distance", "0:0", "--grade-over-time", "0:0"), ("not allowed",)),
    ],
)
def test_cli_refuses_a_bad_road_naming_the_point(args, words):
    p = _cli("simulate", *args)
    assert p.returncode == 2
    for w in words:
        assert w in p.stderr, p.stderr


def test_cli_refuses_a_bad_scenario_file_naming_the_field(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({"duration_s": 30, "mass_kg": 22000, "grade_over_distance": {"x_m": [0, 5, 4], "grade_sin": [0, 0, 0]}, "pedal": {"t_s": [0], "pedal_pct": [10]}}))  # fmt: skip
    p = _cli("simulate", "--scenario-file", str(f))
    assert p.returncode == 2 and "grade_over_distance.x_m" in p.stderr and "x_m[2]" in p.stderr, p.stderr
