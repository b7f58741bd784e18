"""A live ShiftCal server for benchmarks and tests: ``uvicorn backend.main:app`` on a free local port.

One way to start, wait for and stop it, used by the browser tests, the live contention tests and the bench
scripts that drive a real server (``bench/ui_speed.py``, ``bench/hostile_probe.py``).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(
    env_extra: Mapping[str, str],
    *,
    cwd: Path = REPO,
    log_path: Path | None = None,
    startup_s: float = 120.0,
    new_session: bool = False,
) -> tuple[subprocess.Popen, str, dict[str, str]]:
    """Start the server with ``os.environ`` plus ``env_extra`` and wait until ``/api/health`` answers 200.

    Parameters
    ----------
    env_extra : mapping
        Settings for the server (``SHIFTCAL_DATABASE_URL`` at least); the repository is put first on
        ``PYTHONPATH`` so that this checkout is the one served.
    cwd : Path
        The server's working directory.
    log_path : Path, optional
        Where its output goes (discarded when None); the end of it is in the error if it fails to start.
    startup_s : float
        How long to wait for it to become healthy, in s.
    new_session : bool
        Start it in a process group of its own (to kill it and its workers together).

    Returns
    -------
    (process, base URL, environment it was started with)

    Raises
    ------
    RuntimeError
        It exited, or did not become healthy within ``startup_s``.
    """
    port = free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.update(env_extra)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    cmd = [sys.executable, "-m", "uvicorn", "backend.main:app", "--host", "127.0.0.1", "--port", str(port)]
    cmd += ["--log-level", "warning"]
    log = log_path.open("w") if log_path is not None else subprocess.DEVNULL
    try:
        proc = subprocess.Popen(
            cmd, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=new_session
        )
    finally:
        if log_path is not None:
            log.close()  # the server has its own descriptor

    def tail() -> str:
        return log_path.read_text()[-3000:] if log_path is not None and log_path.exists() else "(no log kept)"

    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + startup_s
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}:\n{tail()}")
        try:
            if httpx.get(f"{base}/api/health", timeout=2).status_code == 200:
                return proc, base, env
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            stop_server(proc)
            raise RuntimeError(f"server did not become healthy within {startup_s:.0f} s:\n{tail()}")
        time.sleep(0.25)


def stop_server(proc: subprocess.Popen, timeout_s: float = 15.0) -> None:
    """Terminate the server; kill it if it has not ended within ``timeout_s``."""
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


def api_token(database_url: str, name: str = "bench", role: str = "engineer", label: str = "bench") -> str:
    """A personal API token (one day) of a new account ``name`` with ``role`` on the server's database.

    Made as the tests make theirs (``calib_store.accounts``, the functions behind ``shiftcal user add`` and
    ``shiftcal user token``), in this process: a CLI process per call would cost seconds of imports. Sign-in
    is on by default, so a bench that posts to the API sends ``Authorization: Bearer <token>``.
    """
    from datetime import timedelta

    from sqlmodel import Session

    from calib_store import accounts
    from calib_store.db import make_engine

    engine = make_engine(database_url)
    try:
        with Session(engine) as session:
            user = accounts.create_user(session, name, role)
            secret, _ = accounts.issue_token(session, user, lifetime=timedelta(days=1), label=label)
    finally:
        engine.dispose()
    return secret


@contextmanager
def live_server(env_extra: Mapping[str, str], **kwargs) -> Iterator[tuple[str, dict[str, str]]]:
    """:func:`start_server` as a context: ``(base URL, environment)``, stopped at the end."""
    proc, base, env = start_server(env_extra, **kwargs)
    try:
        yield base, env
    finally:
        stop_server(proc)
