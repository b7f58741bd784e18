"""The Dockerfile (no Docker engine here): what it copies exists, what it runs is a declared console script."""

from __future__ import annotations

import contextlib
import importlib
import io
import json
import shlex
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOCKERFILE = REPO / "Dockerfile"


def instructions() -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) with line continuations joined and comments dropped."""
    out, buf = [], ""
    for raw in DOCKERFILE.read_text().splitlines():
        line = raw.strip()
        if not buf and (not line or line.startswith("#")):
            continue
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        buf += line
        word, _, rest = buf.partition(" ")
        out.append((word.upper(), rest.strip()))
        buf = ""
    return out


def exec_form(args: str) -> list[str]:
    assert args.startswith("["), f"use the exec form (JSON array): {args}"
    return json.loads(args)


def test_base_image_is_python_311_slim():
    assert instructions()[0] == ("FROM", "python:3.11-slim")


def test_every_copied_path_exists():
    copies = [args for word, args in instructions() if word == "COPY"]
    assert copies
    for args in copies:
        parts = [p for p in shlex.split(args) if not p.startswith("--")]
        *sources, _dest = parts
        for src in sources:
            assert (REPO / src).exists(), f"COPY source {src!r} does not exist in the repository"


def test_it_installs_the_package():
    runs = " ".join(args for word, args in instructions() if word == "RUN")
    assert "pip install ." in runs


def test_cmd_is_a_declared_console_script_serving_on_8000():
    (cmd,) = [exec_form(args) for word, args in instructions() if word == "CMD"]
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert cmd[0] in scripts, f"{cmd[0]!r} is not in [project.scripts] {scripts}"
    assert cmd[1:] == ["serve", "--host", "0.0.0.0", "--port", "8000"]
    module, func = scripts[cmd[0]].split(":")
    main = getattr(importlib.import_module(module), func)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stop:
        main([cmd[1], "--help"])
    assert stop.value.code == 0
    assert "--host" in out.getvalue() and "--port" in out.getvalue()


def test_runs_as_a_non_root_user_with_the_database_on_a_volume():
    ins = instructions()
    users = [args for word, args in ins if word == "USER"]
    assert users and users[-1] not in ("root", "0")
    volumes = [v for word, args in ins if word == "VOLUME" for v in exec_form(args)]
    env = " ".join(args for word, args in ins if word == "ENV")
    url = next(tok.split("=", 1)[1] for tok in shlex.split(env) if tok.startswith("SHIFTCAL_DATABASE_URL="))
    assert url.startswith("sqlite:////")
    db_path = url[len("sqlite:///") :]
    assert any(db_path.startswith(v.rstrip("/") + "/") for v in volumes), (db_path, volumes)
    assert [args for word, args in ins if word == "EXPOSE"] == ["8000"]


def test_healthcheck_calls_api_health_without_curl():
    (hc,) = [args for word, args in instructions() if word == "HEALTHCHECK"]
    cmd = exec_form(hc[hc.index("CMD") + 3 :].strip())
    assert cmd[:2] == ["python", "-c"]
    assert "http://127.0.0.1:8000/api/health" in cmd[2] and "curl" not in hc
    compile(cmd[2], "<healthcheck>", "exec")  # the one-liner is valid Python


def test_serve_starts_uvicorn_and_the_healthcheck_passes(tmp_path):
    """``backend.main.serve`` (what ``shiftcal serve`` calls) on a real port; the HEALTHCHECK line succeeds."""
    import os
    import socket
    import subprocess
    import sys
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = os.environ | {
        "SHIFTCAL_DATABASE_URL": f"sqlite:///{tmp_path / 'db' / 'shiftcal.sqlite3'}",
        "SHIFTCAL_SIM_PROCESSES": "0",
        "SHIFTCAL_WARM_UP": "false",
        "SHIFTCAL_LOG_LEVEL": "warning",
    }
    server = subprocess.Popen(
        [sys.executable, "-c", f"from backend.main import serve; serve('127.0.0.1', {port})"], cwd=REPO, env=env
    )
    (hc,) = [args for word, args in instructions() if word == "HEALTHCHECK"]
    check = exec_form(hc[hc.index("CMD") + 3 :].strip())[2].replace("127.0.0.1:8000", f"127.0.0.1:{port}")
    try:
        deadline = time.monotonic() + 60
        while True:
            done = subprocess.run([sys.executable, "-c", check], capture_output=True, timeout=30)
            if done.returncode == 0:
                break
            assert server.poll() is None, "server exited"
            assert time.monotonic() < deadline, done.stderr.decode()[-500:]
            time.sleep(0.3)
        assert (tmp_path / "db" / "shiftcal.sqlite3").is_file()  # created on first start
    finally:
        server.terminate()
        server.wait(timeout=20)
