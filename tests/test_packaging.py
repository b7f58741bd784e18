"""The built wheel: it holds every module and the dashboard, and serves the dashboard from any folder.

The wheel is built offline from a copy of the sources (``pip wheel --no-build-isolation``, with the
setuptools of this environment), unpacked, and the app is run from the unpacked wheel in another folder —
what ``pip install .`` gives a user. ``.ci/run`` does the same with a real ``pip install .`` into a fresh
virtual environment and ``shiftcal serve`` (``.ci/serve_smoke.py``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from calib_store.db import head_revision

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "setup.py", "README.md", "backend", "calib_store", "frontend")


def _tracked(folder: str, pattern: str) -> set[str]:
    """Files of the source tree under ``folder`` (caches and test artifacts left out)."""
    root = REPO / folder
    return {
        str(p.relative_to(root))
        for p in root.rglob(pattern)
        if p.is_file() and "__pycache__" not in p.parts and not p.name.endswith((".pyc", ".pyo"))
    }


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(path, src / name)
    out = tmp_path_factory.mktemp("dist")
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(src)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    (whl,) = out.glob("shiftcal-*.whl")
    return whl


@pytest.mark.slow
def test_the_wheel_holds_every_module_the_dashboard_and_the_migrations(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for pkg in ("backend", "calib_store"):
        missing = {f"{pkg}/{p}" for p in _tracked(pkg, "*.py")} - names
        assert not missing, f"modules missing from the wheel (a package without __init__.py?): {sorted(missing)}"
    dashboard = {f"backend/frontend/{p}" for p in _tracked("frontend", "*")}
    assert "backend/frontend/index.html" in dashboard and not dashboard - names, sorted(dashboard - names)
    revisions = {f"calib_store/migrations/versions/{p}" for p in _tracked("calib_store/migrations/versions", "*.py")}
    assert len(revisions) >= 6 and revisions <= names  # the schema revisions (and their package's __init__.py)
    assert not {n for n in names if n.startswith(("tests/", "frontend/", "bench/"))}  # nothing else at the top
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    runtime = [ln for ln in meta.splitlines() if ln.startswith("Requires-Dist:") and "extra ==" not in ln]
    for tool in ("pytest", "ruff", "playwright", "schemathesis", "hypothesis", "mypy"):
        assert not [ln for ln in runtime if ln.split()[1].lower().startswith(tool)], f"{tool} is a runtime dependency"


@pytest.mark.slow
def test_the_unpacked_wheel_serves_the_dashboard_from_another_folder(wheel, tmp_path):
    site, elsewhere = tmp_path / "site", tmp_path / "elsewhere"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere.mkdir()
    script = f"""
import json, backend
from fastapi.testclient import TestClient
from backend.main import create_app, frontend_dir
from backend.settings import Settings
s = Settings(database_url="sqlite:///{tmp_path / "db.sqlite3"}", warm_up=False, sim_processes=0, sweep_workers=0)
from calib_store import db
with TestClient(create_app(s)) as c:
    home, js, cals = c.get("/"), c.get("/static/js/main.js"), c.get("/api/calibrations")
    state = db.schema_state(c.app.state.engine)
    print(json.dumps({{"backend": backend.__file__, "frontend": str(frontend_dir(s)),
                      "migrations": str(db.MIGRATIONS_DIR), "schema": [state.revision, state.head],
                      "home": [home.status_code, home.headers["content-type"], home.text[:4000]],
                      "js": [js.status_code, js.headers["content-type"]],
                      "cals": [cals.status_code, [x["name"] for x in cals.json()]]}}))
"""
    env = {k: v for k, v in os.environ.items() if not k.startswith("SHIFTCAL_")} | {
        "PYTHONPATH": str(site),
        "SHIFTCAL_AUTH": "off",
    }
    done = subprocess.run(
        [sys.executable, "-c", script], cwd=elsewhere, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    got = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(got["backend"]).is_relative_to(site)  # the unpacked wheel, not the checkout
    assert Path(got["frontend"]) == site / "backend" / "frontend"
    status, ctype, html = got["home"]
    assert status == 200 and ctype.startswith("text/html") and '<script type="module"' in html
    assert got["js"][0] == 200 and "javascript" in got["js"][1]
    assert got["cals"] == [200, ["paper-default"]]
    assert Path(got["migrations"]) == site / "calib_store" / "migrations"  # the revisions shipped in the wheel
    assert got["schema"][0] == got["schema"][1] == head_revision()  # the new database upgraded to the head


def test_the_dockerfile_copies_what_the_build_reads():
    """``pip install .`` in the image needs the same sources as the wheel built here (setup.py included)."""
    copied = set()
    for line in (REPO / "Dockerfile").read_text().splitlines():
        if line.startswith("COPY "):
            *sources, _dest = line.split()[1:]
            copied |= {s.rstrip("/") for s in sources if not s.startswith("--")}
    assert set(SOURCES) <= copied, f"the Dockerfile does not copy {sorted(set(SOURCES) - copied)}"
