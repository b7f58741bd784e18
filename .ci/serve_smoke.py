"""CI: a user install works as the README says — ``shiftcal serve`` started from a folder that is not the
repository serves the dashboard and the API, and runs a simulation.

Usage: ``VENV/bin/python .ci/serve_smoke.py VENV`` (the virtual environment ``pip install .`` went into).
Only the standard library; every wait is bounded; the server is stopped at the end, whatever happens.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

TEST_TOOLS = ("pytest", "ruff", "playwright", "schemathesis", "hypothesis", "mypy")


def fail(message: str) -> None:
    print(f"serve_smoke: FAILED: {message}", file=sys.stderr)
    raise SystemExit(1)


# the signed-in session (cookie and CSRF token) once main() has logged in
SESSION: dict[str, str] = {}


def request(url: str, body: dict | None = None, timeout_s: float = 30.0) -> tuple[int, bytes, str]:
    status, data, headers = request_full(url, body, timeout_s)
    return status, data, headers.get("Content-Type", "")


def request_full(url: str, body: dict | None = None, timeout_s: float = 30.0):
    data = json.dumps(body).encode() if body is not None else None
    headers = {"Content-Type": "application/json"} if data else {}
    if SESSION:
        headers["Cookie"] = SESSION["cookie"]
        if data is not None:
            headers["X-CSRF-Token"] = SESSION["csrf"]
    req = urllib.request.Request(url, data=data, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as r:
            return r.status, r.read(), r.headers
    except urllib.error.HTTPError as e:
        return e.code, e.read(), e.headers


def sign_in(base: str, server_log: Path) -> None:
    """Sign in as the first start's admin, with the password it printed once (as the README says)."""
    m = re.search(r"created the account 'admin' with the password\s+(\S+)\s", server_log.read_text())
    if not m:
        fail(f"the first start printed no admin password:\n{server_log.read_text()[-2000:]}")
    status, body, _ = request(f"{base}/api/calibrations")
    if status != 401:
        fail(f"GET /api/calibrations without signing in gave {status}, not 401")
    status, body, headers = request_full(f"{base}/api/auth/login", {"name": "admin", "password": m.group(1)})
    cookie = next((c.split(";", 1)[0] for c in headers.get_all("Set-Cookie") or [] if c.startswith("shiftcal_")), "")
    if status != 200 or not cookie:
        fail(f"POST /api/auth/login gave {status}: {body[:300]!r}")
    SESSION.update(cookie=cookie, csrf=json.loads(body)["csrf_token"])
    print("serve_smoke: signed in as admin with the password printed at the first start")


def main(venv: Path) -> None:
    python, shiftcal = venv / "bin" / "python", venv / "bin" / "shiftcal"
    if not shiftcal.is_file():
        fail(f"{shiftcal} is missing: the console script was not installed")
    repo = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="shiftcal-user-") as tmp:
        folder = Path(tmp)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("SHIFTCAL_", "PYTHON"))}
        # the installed package, not the checkout, and none of the developer's tools
        probe = subprocess.run(
            [
                str(python),
                "-c",
                "import importlib.util as u, json, backend; "
                f"print(json.dumps([backend.__file__, [m for m in {TEST_TOOLS!r} if u.find_spec(m)]]))",
            ],
            cwd=folder,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        if probe.returncode:
            fail(f"import backend failed: {probe.stderr[-2000:]}")
        where, tools = json.loads(probe.stdout)
        if Path(where).resolve().is_relative_to(repo) or not Path(where).resolve().is_relative_to(venv.resolve()):
            fail(f"backend is imported from {where}, not from the virtual environment")
        if tools:
            fail(f"a user install pulled in test tools: {tools}")
        print(f"serve_smoke: backend from {where}; no test tools installed")

        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        base = f"http://127.0.0.1:{port}"
        log = (folder / "server.log").open("w")
        t0 = time.monotonic()
        server = subprocess.Popen(
            [str(shiftcal), "serve", "--port", str(port)],
            cwd=folder,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            deadline = t0 + 180
            while True:
                if server.poll() is not None:
                    fail(
                        f"shiftcal serve exited with {server.returncode}:\n{(folder / 'server.log').read_text()[-3000:]}"
                    )
                try:
                    status, body, _ = request(f"{base}/api/health", timeout_s=5)
                    if status == 200:
                        break
                except OSError:
                    pass
                if time.monotonic() > deadline:
                    fail("the server did not answer /api/health within 180 s")
                time.sleep(0.5)
            print(f"serve_smoke: /api/health after {time.monotonic() - t0:.1f} s: {body.decode()}")

            status, body, ctype = request(f"{base}/")
            if status != 200 or "text/html" not in ctype or b'type="module"' not in body:
                fail(f"GET / gave {status} {ctype}: {body[:300]!r}")
            for path, kind in (
                ("/static/js/main.js", "javascript"),
                ("/static/css/app.css", "css"),
                ("/vendor/plotly.min.js", "javascript"),
            ):
                status, body, ctype = request(f"{base}{path}")
                if status != 200 or kind not in ctype or not body:
                    fail(f"GET {path} gave {status} {ctype}")
            log.flush()
            sign_in(base, folder / "server.log")
            status, body, _ = request(f"{base}/api/calibrations")
            names = [c["name"] for c in json.loads(body)] if status == 200 else []
            if "paper-default" not in names:
                fail(f"GET /api/calibrations gave {status}: {body[:300]!r}")
            print(f"serve_smoke: dashboard (/, its modules, plotly) and /api/calibrations {names} served")

            t1 = time.monotonic()
            status, body, _ = request(
                f"{base}/api/simulations", {"scenario": "hill-10deg", "strategy": "adaptive"}, timeout_s=300
            )
            run = json.loads(body) if status == 201 else None
            if run is None or not run.get("summary", {}).get("shifts"):
                fail(f"POST /api/simulations gave {status}: {body[:500]!r}")
            print(
                f"serve_smoke: simulation run {run['id']} stored in {time.monotonic() - t1:.1f} s "
                f"(kernel compiled on first use), {len(run['summary']['shifts'])} shifts"
            )
        finally:
            try:
                os.killpg(server.pid, signal.SIGTERM)
                server.wait(timeout=30)
            except ProcessLookupError:
                pass  # the server had exited already (its failure was reported above)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
                server.wait(timeout=10)
            log.close()
    print("serve_smoke: ok")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
