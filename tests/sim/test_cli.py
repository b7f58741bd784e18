"""The ``shiftcal simulate`` command as a user runs it."""

import json
import subprocess
import sys

import numpy as np


def run(*args):
    return subprocess.run([sys.executable, "-m", "backend.cli", *args], capture_output=True, text=True, timeout=120)


def test_simulate_json_summary(tmp_path):
    trace = tmp_path / "t.csv"
    p = run(
        "simulate", "--scenario", "hill-10deg", "--mass-kg", "22000", "--seed", "1", "--json", "--trace", str(trace)
    )
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert {"scenario", "strategy", "mass_kg", "duration_s", "dt_s", "shifts", "metrics"} <= set(s)
    assert s["scenario"] == "hill-10deg" and s["mass_kg"] == 22000.0 and s["dt_s"] == 0.01
    data = np.genfromtxt(trace, delimiter=",", names=True)
    assert data.shape == (6000,)
    assert "speed_kmh" in data.dtype.names
    assert data["gear"].max() >= 2


def test_simulate_text_and_errors():
    p = run("simulate", "--scenario", "throttle-ramp", "--no-noise")
    assert p.returncode == 0 and "1→2" in p.stdout
    p = run("simulate", "--scenario", "no-such-hill")
    assert p.returncode == 2 and "unknown scenario" in p.stderr
