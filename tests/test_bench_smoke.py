"""Every script in ``bench/`` runs at its smoke size and prints its headline figures (issue 29, item 7).

Nothing else runs the benches, and they rotted unseen: with sign-in on by default ``api_load.py`` got only
401 (and 429 from the per-user rate limit), ``hostile_probe.py`` stopped on a 401 body, ``store_speed.py``
stopped with ``NoChange`` (an edit of a value at its limit changed nothing) and ``auth_overhead.py`` timed
422 refusals of empty edits as its "audited write".

Each bench takes ``--smoke``: a tiny size that still goes through every part of it (the real sizes stay
the defaults for manual runs); timing goals are printed but not judged at that size.  The test runs
``python bench/NAME.py --smoke`` from the repository root in a subprocess and asserts exit status 0 and
that the output has the bench's headline figures (``HEADLINES``: numbers, not just a line).  A bench that
cannot run here (no Chromium, not a git checkout) prints ``skipped: <reason>`` and the test skips with it.

The scripts are discovered: a new file in ``bench/`` fails here until it takes ``--smoke`` and has its
headline figures in ``HEADLINES``, or is named in ``NOT_BENCHES`` with the reason.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "bench"
#: files in bench/ that are not benches (and so have no smoke run), with the reason
NOT_BENCHES = {
    # start, wait for and stop a live server: imported by the server benches and the browser tests
    "live_server.py": "a helper module the benches import, not a script (no __main__)",
}
TIMEOUT_S = 600.0

N = r"-?\d[\d,]*(?:\.\d+)?"  # a printed number: 12, -0.73, 636,335, 1.5
#: per bench: regular expressions (multi-line) its smoke output must match, the figures it exists to print
HEADLINES: dict[str, list[str]] = {
    "api_load.py": [
        r"requests ok +[1-9]\d*$",
        rf"throughput +{N} req/s",
        rf"latency p50 +{N} ms",
        rf"latency p95 +{N} ms",
        rf"CPU per request: server {N} ms",
        r"errors +0$",  # signed in and under the (raised) rate limit: no 401, no 429
    ],
    "auth_overhead.py": [
        rf"sign-in off \(reference\) +{N} +{N}x",
        rf"API token +{N} +{N}x",
        rf"session cookie +{N} +{N}x",
        rf"password sign-in \(argon2id\) +{N} +{N}x",
        rf"audited write with session \+ CSRF +{N} +{N}x",
    ],
    "delay_resolution.py": [
        r"^ +25 +\d+ +\d+$",
        r"launches +\d+ +without +\d+",
        rf"true 25\.0 seed 0: grid +\d+ → +{N} ± {N} ms",
        rf"three drives: \|error\| max {N} ms, \|z\| max {N}",
    ],
    "energy_cycles.py": [
        rf"vecto-regional-delivery +14\.4 baseline +{N} +{N} +{N} +\d+",
        rf"vecto-regional-delivery +14\.4 adaptive +{N} +{N} +{N} +\d+",
        rf"recovered into the cells {N} kWh = {N} %",
        rf"60 s hill-10deg {N} ms wall / {N} ms CPU",
    ],
    "estimation_bound.py": [
        rf"^ +14\.4 t +0(?: +{N}){{6}}$",
        rf"22->8 t on 0\.00 sin +0(?: +{N}){{7}}$",
        rf"stop-and-go +14\.4 t +seed 0: bound +{N} s +estimator +{N} s",
    ],
    "estimator_accuracy.py": [
        rf"^estimator-hill@6\.8t +0 +{N} +{N}",
        r"paper estimator cases \(Figs\. 6-8\): \d+ runs \| \d+/\d+",
        rf"warm 60 s / 6,000-step run: baseline {N} ms, adaptive {N} ms",
    ],
    "fuzzy_limits.py": [
        rf"paper system \(reference\): +{N} ms, map \d+ x \d+",
        rf"3 sets per input: +{N} ms, map \d+ x \d+, +{N} x reference",
    ],
    "fuzzy_speed.py": [
        rf"compute\(\): +{N} ms per call",
        rf"from compiled code: +{N} ns per call",
        rf"hill-10deg 60 s, baseline: +{N} ms per run",
        rf"hill-10deg 60 s, adaptive: +{N} ms per run",
        rf"sweep \d+ × \d+ × 2 = \d+ runs: in-process +{N} s, 2 workers +{N} s",
    ],
    "hostile_probe.py": [
        rf"reference GET /api/health: {N} ms",
        r"^1a fuzzy 3x3 edit: 201 .* in \d+ ms$",  # signed in: the edit went through
        r"^1b concurrent write to another calibration during it: 201 ",
        r"^1c simulation run stored during it: 201 .* in \d+ ms$",
        r"^2c empty change: 422 ",
        r"^6e schema states increasing t_s: (True|False)$",
        r"^6f sweep 202; worker processes alive after kill -9 of the server: \d+ of [1-9]\d*",
    ],
    "results_table.py": [
        rf"`throttle-ramp` \(Fig\. 2\), baseline \| 1→2 {N} s, 2→3 {N} s",
        rf"`hill-10deg`.*adaptive.*1→2 {N} s",
        r"^1 block\(s\) up to date$",
    ],
    "real_drives.py": [
        rf"^regional-delivery-drop-flat +0 +{N} +{N} +{N}",
        rf"real drives: \d+ rounds, \d+ load changes \| mass published {N}-{N} %",
    ],
    "sim_speed.py": [
        rf"60 s hill-10deg \(baseline\): wall +{N} ms, CPU +{N} ms .* {N}× FASTSim",
        rf"1,800 s cycle +\(adaptive\): wall +{N} ms, CPU +{N} ms",
        rf"\d+ independent runs on \d+ processes: {N} s",
        rf"whole 'shiftcal simulate' process: median {N} s",
    ],
    "sqlite_open_race.py": [rf"\d+ of 5 rounds had a failing engine \(3 engines each\), {N} s"],
    "store_speed.py": [
        rf"filled 30 versions in {N} s \({N} ms per version\)",
        rf"^create_version +{N} +{N} +20 ",
        rf"^diff_versions +{N} +{N} +20 ",
        rf"^list_versions \(\d+\) +{N} +{N} +50 ",
    ],
    "trace_identity.py": [r"1 scenarios × 2 strategies against HEAD: \d+ columns differ, \d+ new"],
    "ui_speed.py": [rf"^{k} +{N} +{N} +{N} +\d+ " for k in ("open", "cursor", "3-D", "diff", "compare")],
}


def _benches() -> list[str]:
    return sorted(p.name for p in BENCH.glob("*.py") if p.name not in NOT_BENCHES)


def test_every_file_in_bench_is_a_bench_with_headlines_or_named_as_not_one():
    files = {p.name for p in BENCH.glob("*.py")}
    assert set(NOT_BENCHES) <= files, f"NOT_BENCHES names files that are gone: {sorted(set(NOT_BENCHES) - files)}"
    assert set(HEADLINES) <= files, f"HEADLINES names benches that are gone: {sorted(set(HEADLINES) - files)}"
    missing = sorted(set(_benches()) - set(HEADLINES))
    assert not missing, f"give {missing} a --smoke size and its headline figures in HEADLINES (this file)"
    for name in NOT_BENCHES:
        assert "__main__" not in (BENCH / name).read_text(), f"{name} is a script: smoke-run it instead"


@pytest.mark.parametrize("name", _benches())
def test_bench_runs_at_its_smoke_size(name):
    if name not in HEADLINES:
        pytest.fail(f"bench/{name} has no headline figures in HEADLINES (tests/test_bench_smoke.py)")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, str(BENCH / name), "--smoke"],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    wall = time.perf_counter() - t0
    out = res.stdout
    where = (
        f"bench/{name} --smoke: exit {res.returncode} after {wall:.1f} s\n"
        f"--- stdout\n{out[-4000:]}\n--- stderr\n{res.stderr[-4000:]}"
    )
    assert res.returncode == 0, where
    skipped = re.search(r"^skipped: (.+)$", out, re.MULTILINE)
    if skipped:
        pytest.skip(f"bench/{name}: {skipped.group(1)}")
    missing = [h for h in HEADLINES[name] if not re.search(h, out, re.MULTILINE)]
    assert not missing, f"headline figures not printed: {missing}\n{where}"
    print(f"bench/{name} --smoke: {wall:.1f} s")
