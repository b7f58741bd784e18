"""Probe a live ShiftCal server the way issue 12 did: hostile input and contention.

Starts ``uvicorn backend.main:app`` (the code on ``PYTHONPATH``) on a temporary SQLite database, or uses
``--url``.  Prints one line per numbered point of issue 12 (``1a`` ... ``6e``): what was sent and what came
back.  Run it on two trees to compare them::

    PYTHONPATH=/work/main python bench/hostile_probe.py            # before
    PYTHONPATH=/work/wt12 python bench/hostile_probe.py            # after
    ... --big 150000                                               # point 5 with a 150,000-parameter DCM

Timings are printed in ms next to a reference measured in the same run (a plain ``GET /api/health``).

Sign-in is on, as in production: the probe makes an engineer account ``probe`` and an API token for it on
the server's database and sends ``Authorization: Bearer`` (``--token`` for a server given by ``--url``).
``paper-default`` is read-only by default, so point 1's fuzzy edit goes to a copy of it (``edited``).

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): point 1's edit with 3 sets per input.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench import live_server  # noqa: E402


def start_server(tmp: Path, **env_extra: str) -> tuple[subprocess.Popen, str]:
    """A server on a fresh SQLite database in ``tmp`` (its own process group, so that kill -9 reaches it)."""
    env = {
        "SHIFTCAL_DATABASE_URL": f"sqlite:///{tmp / 'probe.sqlite3'}",
        "SHIFTCAL_WARM_UP": "false",
        "SHIFTCAL_SIM_PROCESSES": "0",
        "SHIFTCAL_SWEEP_WORKERS": "0",
        "SHIFTCAL_ADMIN_PASSWORD": secrets.token_urlsafe(15),  # (not printed: the probe signs in with a token)
    } | env_extra
    proc, base, _ = live_server.start_server(env, cwd=tmp, log_path=tmp / "server.log", new_session=True)
    return proc, base


def probe_token(tmp: Path) -> str:
    """An API token of a new engineer ``probe`` on the database of the server :func:`start_server` started."""
    return live_server.api_token(f"sqlite:///{tmp / 'probe.sqlite3'}", "probe", "engineer", "hostile probe")


stop_server = live_server.stop_server


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class Failed:
    """Stands in for a response when the request itself failed (connection reset, server gone)."""

    def __init__(self, exc: Exception) -> None:
        self.status_code, self.text, self.headers = 0, f"request failed: {type(exc).__name__}: {exc}", {}

    def json(self):
        return {"detail": {}}


def safe(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except httpx.HTTPError as exc:
        return Failed(exc)


def short(r, n: int = 110) -> str:
    body = r.text.replace("\n", " ")
    return f"{r.status_code} {body[:n]}"


def fuzzy_system(n_sets: int) -> dict:
    """A valid fuzzy system with ``n_sets`` triangular sets per input and 5 output sets."""

    def var(name, unit, lo, hi, n):
        step = (hi - lo) / (n - 1)
        sets = [
            {
                "name": f"S{i}",
                "a": max(lo, lo + (i - 1) * step),
                "b": min(hi, lo + i * step),
                "c": min(hi, lo + (i + 1) * step),
            }
            for i in range(n)
        ]
        return {"name": name, "unit": unit, "universe": [lo, hi], "sets": sets}

    out = var("offset", "km/h", 0.0, 10.0, 5)
    out["sets"] = [
        {"name": n, **s}
        for n, s in zip(
            ["VS", "S", "M", "B", "VB"], [{k: v for k, v in s.items() if k != "name"} for s in out["sets"]], strict=True
        )
    ]
    names = ["VS", "S", "M", "B", "VB"]
    rules = [[names[min(4, (i + j) * 5 // (2 * n_sets))] for j in range(n_sets)] for i in range(n_sets)]
    return {
        "mass": var("mass", "kg", 6800.0, 22000.0, n_sets),
        "grade": var("grade", "sin", 0.0, 0.2, n_sets),
        "offset": out,
        "rules": rules,
        "output_resolution": 0.05,
    }


def head(c: httpx.Client, name: str) -> int:
    return c.get(f"/api/calibrations/{name}").json()["head_version"]


def probe(base: str, proc: subprocess.Popen | None, big: int, sets: int, token: str | None) -> None:
    auth = {"Authorization": f"Bearer {token}"} if token else {}
    c = httpx.Client(base_url=base, timeout=600, headers=auth)
    t = time.perf_counter()
    c.get("/api/health")
    ref_ms = (time.perf_counter() - t) * 1e3
    print(f"reference GET /api/health: {ref_ms:.1f} ms")
    for n in ("other", "third", "edited"):
        r = c.post("/api/calibrations", json={"name": n, "author": "probe", "from_calibration": "paper-default"})
        if r.status_code != 201:
            raise SystemExit(f"hostile_probe: copying paper-default to {n!r}: {short(r, 300)}")

    # 1 ------------------------------------------------------------------------------------------------
    up12 = c.get("/api/calibrations/other/versions/1").json()["dataset"]["parameters"]["SHFT_Up12_kmh"]["values"]
    fz = fuzzy_system(sets)
    res: dict = {}

    def fuzzy_edit():
        t0 = time.perf_counter()
        r = safe(c.post, "/api/calibrations/edited/versions", json={"base_version": 1, "author": "probe", "fuzzy": fz})
        res["fuzzy"] = (r, (time.perf_counter() - t0) * 1e3)

    th = threading.Thread(target=fuzzy_edit)
    th.start()
    time.sleep(1.0)
    others = []
    with httpx.Client(base_url=base, timeout=600, headers=auth) as c2:
        for i in range(3):
            t0 = time.perf_counter()
            values = [v + 0.1 * (i + 1) for v in up12]
            r = safe(
                c2.post,
                "/api/calibrations/other/versions",
                json={"base_version": 1 + i, "author": "probe", "changes": {"SHFT_Up12_kmh": {"values": values}}},
            )
            others.append((r, (time.perf_counter() - t0) * 1e3))
        t0 = time.perf_counter()
        run = safe(c2.post, "/api/simulations", json={"scenario": "hill-10deg", "calibration": "third"})
        run_ms = (time.perf_counter() - t0) * 1e3
    th.join()
    r, ms = res["fuzzy"]
    print(f"1a fuzzy {sets}x{sets} edit: {short(r, 60)} in {ms:.0f} ms")
    for r, ms in others:
        print(f"1b concurrent write to another calibration during it: {short(r, 90)} in {ms:.0f} ms")
    print(f"1c simulation run stored during it: {short(run, 60)} in {run_ms:.0f} ms")
    print(f"1d SQL in an error body: {any('SELECT' in x.text or 'UPDATE' in x.text for x, _ in others)}")
    fz40 = fuzzy_system(40)
    t0 = time.perf_counter()
    r = c.post(
        "/api/calibrations/third/versions", json={"base_version": head(c, "third"), "author": "probe", "fuzzy": fz40}
    )
    print(f"1e fuzzy 40x40 edit: {short(r, 90)} in {(time.perf_counter() - t0) * 1e3:.0f} ms")

    # 2 ------------------------------------------------------------------------------------------------
    def edit(changes, name="other"):
        return c.post(
            f"/api/calibrations/{name}/versions",
            json={"base_version": head(c, name), "author": "probe", "changes": changes},
        )

    print("2a limits moved with the value:", short(edit({"AMT_SyncRate_rpmps": {"values": -1e9, "min": None}})))
    print("2b required parameter removed:", short(edit({"SHFT_Up12_kmh": None})))
    n0 = head(c, "other")
    r = edit({})
    print(f"2c empty change: {short(r)} (head {n0} -> {head(c, 'other')})")
    r = edit({"X" * 100_000: {"kind": "scalar", "values": 1.0}})
    print("2d 100,000-character parameter name:", short(r))
    r = edit({"SHFT_Up12_kmh": {"description": "bell\x07 and\x1b[31m escape"}})
    print("2e control characters in a description:", short(r))

    # 4 ------------------------------------------------------------------------------------------------
    def imp(content: bytes, filename="x.json"):
        return safe(
            c.post,
            "/api/calibrations/other/import",
            files={"file": (filename, io.BytesIO(content))},
            data={"author": "probe"},
        )

    ds = {"format": "shiftcal-calibration", "dataset": {"parameters": {}}}
    for label, fv in (("null", "null"), ("a list", "[1]"), ("1e400", "1e400")):
        doc = json.dumps(ds)[:-1] + f', "format_version": {fv}}}'
        print(f"4a JSON import, format_version {label}:", short(imp(doc.encode())))
    print("4b 100,000-deep JSON:", short(imp(b"[" * 100_000 + b"]" * 100_000)))
    if proc is not None and proc.poll() is not None:
        print(f"   the server died (exit code {proc.returncode}); restart it to go on")
        return
    r = edit({"SHFT_Up12_kmh": {"description": "nul\x00byte"}})
    print("4c description with U+0000:", short(r))
    if r.status_code == 201:
        n = head(c, "other")
        print(
            "   then CDFX export:",
            short(c.get(f"/api/calibrations/other/versions/{n}/export", params={"format": "cdfx"}), 80),
        )
    n0 = head(c, "other")
    r = imp(b"KONSERVIERUNG_FORMAT 2.0\n\nFESTWERT SHFT_Broken\n  WERT abc\nEND\n", "bad.dcm")
    print(f"4d malformed DCM block: {short(r, 90)} (head {n0} -> {head(c, 'other')})")

    # 5 ------------------------------------------------------------------------------------------------
    if big:
        lines = ["KONSERVIERUNG_FORMAT 2.0", ""]
        for i in range(big):
            lines += [f"FESTWERT P{i}", f"  WERT {i}", "END", ""]
        blob = "\n".join(lines).encode()
        rss0 = rss_mb(proc.pid) if proc else float("nan")
        t0 = time.perf_counter()
        r = c.post(
            "/api/calibrations/third/import", files={"file": ("big.dcm", io.BytesIO(blob))}, data={"author": "probe"}
        )
        print(
            f"5a {big}-parameter DCM ({len(blob) / 1e6:.1f} MB): {short(r, 80)} in "
            f"{(time.perf_counter() - t0) * 1e3:.0f} ms"
        )
        t0 = time.perf_counter()
        g = c.get("/api/calibrations/third")
        print(
            f"5b GET the calibration: {g.status_code} in {(time.perf_counter() - t0) * 1e3:.0f} ms "
            f"(reference {ref_ms:.1f} ms)"
        )
        t0 = time.perf_counter()
        g = c.get(f"/api/calibrations/third/versions/{head(c, 'third')}")
        print(f"5c GET its head version: {g.status_code} in {(time.perf_counter() - t0) * 1e3:.0f} ms")
        t0 = time.perf_counter()
        w = c.post(
            "/api/calibrations/third/versions",
            json={
                "base_version": head(c, "third"),
                "author": "probe",
                "changes": {"SHFT_Up12_kmh": {"description": "x"}},
            },
        )
        print(f"5d a write to it: {w.status_code} in {(time.perf_counter() - t0) * 1e3:.0f} ms")
        print(f"5e server RSS: {rss0:.0f} MB before, {rss_mb(proc.pid) if proc else float('nan'):.0f} MB after")

    # 6 ------------------------------------------------------------------------------------------------
    spec = c.get("/openapi.json").json()
    op = spec["paths"]["/api/calibrations/{name}/versions"]["post"]
    r = c.post("/api/calibrations/other/versions", json={"base_version": "x"})
    documented = op["responses"].get("422", {})
    print(
        f"6a 422 body keys {sorted(r.json()['detail'])}; documented 422 schema: "
        f"{json.dumps(documented.get('content', {}).get('application/json', {}).get('schema'))[:90]}"
    )
    r = c.post("/api/calibrations/other/versions", content=b"{not json", headers={"content-type": "application/json"})
    print(f"6b unparsable body: {r.status_code}; documented: {str(r.status_code) in op['responses']}")
    r = c.options("/api/calibrations")
    print(f"6c OPTIONS /api/calibrations: {r.status_code} Allow: {r.headers.get('allow')}")
    for v in (0, "yes"):
        r = c.post("/api/simulations", json={"scenario": "hill-10deg", "noise": v})
        print(f"6d noise: {v!r}: {short(r, 80)}")
    prof = spec["components"]["schemas"].get("GradeProfile", {})
    print("6e schema states increasing t_s:", "increasing" in json.dumps(prof).lower())
    c.close()


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        kids = subprocess.run(["pgrep", "-P", str(todo.pop())], capture_output=True, text=True).stdout.split()
        out += [int(k) for k in kids]
        todo += [int(k) for k in kids]
    return out


def _running(pid: int) -> bool:
    """The process exists and is not a zombie (an ended child nobody has reaped yet)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def workers_outlive(tmp: Path) -> None:
    """6f: a sweep running in worker processes, then kill -9 of the server: do its workers end?"""
    proc, base = start_server(tmp, SHIFTCAL_SIM_PROCESSES="1", SHIFTCAL_SWEEP_WORKERS="2")
    token = probe_token(tmp)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and httpx.get(f"{base}/api/health").json().get("simulator") != "ready":
        time.sleep(0.5)
    r = httpx.post(
        f"{base}/api/sweeps",
        headers={"Authorization": f"Bearer {token}"},
        json={
            "masses_kg": [6800, 14400, 22000, 30000],
            "peak_grades_deg": [2, 4, 6, 8, 10, 12],
            "strategies": ["baseline", "adaptive"],
        },
    )
    deadline = time.monotonic() + 60  # sweep workers spawned (beside the simulation worker and resource tracker)
    while len(kids := _descendants(proc.pid)) < 3 and time.monotonic() < deadline:
        time.sleep(0.25)
    time.sleep(1.0)  # and busy
    kids = _descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    t_kill = time.monotonic()
    alive = kids
    while alive and time.monotonic() < t_kill + 10.0:  # up to 10 s for them to notice and end
        time.sleep(0.25)
        alive = [k for k in kids if _running(k)]
    print(
        f"6f sweep {r.status_code}; worker processes alive after kill -9 of the server: {len(alive)} of "
        f"{len(kids)} ({'all gone' if not alive else 'still there'} {time.monotonic() - t_kill:.1f} s after)"
    )
    for k in alive:
        os.kill(k, signal.SIGKILL)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", help="probe this server instead of starting one")
    ap.add_argument("--big", type=int, default=0, help="parameters of the big DCM of point 5 (0: skip)")
    ap.add_argument("--sets", type=int, default=40, help="fuzzy sets per input of the edit of point 1")
    ap.add_argument("--no-kill", action="store_true", help="skip point 6f")
    ap.add_argument("--only-kill", action="store_true", help="only point 6f")
    ap.add_argument("--token", help="API token for the server of --url (sign-in is on by default)")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: point 1 with 3 sets per input")
    args = ap.parse_args(argv)
    if args.smoke:
        args.sets = 3
    with tempfile.TemporaryDirectory(prefix="shiftcal-probe-") as tmp:
        if args.url:
            probe(args.url, None, args.big, args.sets, args.token)
        elif args.only_kill:
            pass
        else:
            proc, base = start_server(Path(tmp))
            token = probe_token(Path(tmp))
            try:
                probe(base, proc, args.big, args.sets, token)
            finally:
                if proc.poll() is not None:
                    print(
                        f"server exited with {proc.returncode}; its log ends:\n"
                        + (Path(tmp) / "server.log").read_text()[-2000:]
                    )
                stop_server(proc)
        if not args.no_kill and not args.url:
            (Path(tmp) / "k").mkdir()
            workers_outlive(Path(tmp) / "k")


if __name__ == "__main__":
    main()
