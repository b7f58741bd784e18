"""The frontend's JavaScript unit tests (``node --test frontend/tests``) and a cross-check of the browser's
fuzzy evaluator (``frontend/js/fuzzy.js``) against the server's (``backend.tcu.fuzzy.evaluate``)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(NODE is None, reason="node is not installed (apt-get install nodejs)")


def test_node_unit_tests_pass():
    r = subprocess.run([NODE, "--test", "frontend/tests/"], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "# fail 0" in r.stdout


def test_browser_fuzzy_evaluator_matches_the_server(tmp_path):
    from backend.tcu.fuzzy import default_fuzzy_system, evaluate

    fs = default_fuzzy_system()
    lo_m, hi_m = fs.mass.universe
    lo_g, hi_g = fs.grade.universe
    mass = np.linspace(lo_m, hi_m, 23)
    grade = np.linspace(lo_g, hi_g, 19)
    (tmp_path / "fz.json").write_text(
        json.dumps({"fz": fs.model_dump(mode="json"), "mass": mass.tolist(), "grade": grade.tolist()})
    )
    script = tmp_path / "eval.mjs"
    script.write_text(
        f"import {{ readFileSync }} from 'node:fs';\n"
        f"import {{ surface }} from {json.dumps((REPO / 'frontend/js/fuzzy.js').as_uri())};\n"
        f"const d = JSON.parse(readFileSync({json.dumps(str(tmp_path / 'fz.json'))}, 'utf8'));\n"
        "process.stdout.write(JSON.stringify(surface(d.fz, d.mass, d.grade)));\n"
    )
    r = subprocess.run([NODE, str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    js = np.asarray(json.loads(r.stdout))
    gm, gg = np.meshgrid(mass, grade)
    py = evaluate(fs, gm, gg)
    assert js.shape == py.shape == (19, 23)
    # the browser samples the output universe (discrete centroid), the server integrates exactly
    step = fs.output_resolution
    assert np.max(np.abs(js - py)) < 2 * step, np.max(np.abs(js - py))
    assert np.ptp(py) > 1.0, "the surface is not flat (the comparison means something)"
