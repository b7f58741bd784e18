"""Load test of ``POST /api/simulations`` against a real uvicorn server.

Starts ``shiftcal serve`` (``backend.main.serve``) on 127.0.0.1 with a temporary SQLite database,
waits until the simulator kernel is warm in every worker, then runs ``--clients`` concurrent clients
(default 20) that post ``hill-10deg`` simulations for ``--seconds`` (default 30) and prints p50/p95/p99
latency, throughput and the error count.  Goal (issue 6): p95 ≤ 150 ms with no errors.

Sign-in is on, as in production: the bench makes an engineer account and an API token for it on the
server's database (``calib_store.accounts``, what ``shiftcal user add`` / ``token`` do), and every request
carries ``Authorization: Bearer``.  The per-user rate limit of simulations
(``SHIFTCAL_SIMULATIONS_PER_MINUTE``, 120 by default) is raised on the server it starts, so that the
figures are the simulator's and the request path's, not the limiter's; a 429 still counts as an error
(with its ``Retry-After``).

Every request uses a new seed by default, so every request really simulates (no two requests are the
same work; the server has no result cache either way); ``--same-seed`` posts the identical request.

Besides latency it prints the CPU time the server's processes (uvicorn + simulation workers) and the
load generator spent per request, the share of the machine's CPU the benchmark got, and the server's
own breakdown from the ``Server-Timing`` header (prepare, sim, queue, store; mean ms).  With 20 clients
in a closed loop the latency is about ``20 / throughput``, and the throughput is at most
``cores / CPU per request``: on 2 cores at ~11 ms per request that is ~180 req/s, ~110 ms mean latency,
so the 150 ms p95 goal needs a machine that is otherwise idle.

Usage::

    python bench/api_load.py [--clients 20] [--seconds 30] [--workers 2] [--strategy baseline] [--smoke]

``--smoke``: the size CI runs (``tests/test_bench_smoke.py``): 2 clients for 2 s after a 0.5 s warm-up; the
latency goal is printed but not judged (exit status 1 only for errors or no request served).
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import os
import secrets
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from bench.live_server import api_token  # noqa: E402

#: per-user simulations per minute on the server the bench starts (the default 120 would cap the load)
RATE_LIMIT = 1_000_000


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port: int, db_url: str, workers: int) -> tuple[subprocess.Popen, dict[str, str]]:
    env = os.environ | {
        "SHIFTCAL_DATABASE_URL": db_url,
        "SHIFTCAL_WORKERS": str(workers),
        "SHIFTCAL_LOG_LEVEL": "warning",
        "SHIFTCAL_SIMULATIONS_PER_MINUTE": str(RATE_LIMIT),
        # the first start creates admin; a password given here keeps the generated one off the output
        "SHIFTCAL_ADMIN_PASSWORD": secrets.token_urlsafe(15),
        "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
    }
    code = f"from backend.main import serve; serve('127.0.0.1', {port})"
    return subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=env), env


def wait_ready(base: str, proc: subprocess.Popen, workers: int, timeout_s: float = 180.0) -> None:
    """Until /api/health reports the simulator ready, several times in a row (every worker)."""
    deadline = time.monotonic() + timeout_s
    ready_in_a_row = 0
    with httpx.Client(base_url=base, timeout=5.0) as c:
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise RuntimeError(f"server exited with code {proc.returncode}")
            try:
                h = c.get("/api/health").json()
                ready_in_a_row = ready_in_a_row + 1 if h.get("simulator") == "ready" else 0
            except (httpx.HTTPError, ValueError):
                ready_in_a_row = 0
            if ready_in_a_row >= 4 * workers:
                return
            time.sleep(0.25)
    raise RuntimeError("server did not become ready in time")


class HttpConnection:
    """A minimal keep-alive HTTP/1.1 client on asyncio streams.

    The load generator shares the 2 cores with the server, so it must cost little CPU per request:
    httpx spends several times more per request than this.
    """

    def __init__(self, host: str, port: int, token: str) -> None:
        self.host, self.port, self.token = host, port, token
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def post_json(self, path: str, payload: bytes) -> tuple[int, bytes, str]:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        head = (
            f"POST {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
            f"Authorization: Bearer {self.token}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(payload)}\r\n\r\n"
        ).encode()
        self.writer.write(head + payload)
        await self.writer.drain()
        status_line = await self.reader.readline()
        if not status_line:
            raise ConnectionError("server closed the connection")
        status = int(status_line.split()[1])
        length, close, timing, retry = 0, False, "", ""
        while True:
            line = await self.reader.readline()
            if line in (b"\r\n", b"\n", b""):
                break
            key, _, value = line.decode("latin-1").partition(":")
            key = key.strip().lower()
            if key == "content-length":
                length = int(value)
            elif key == "server-timing":
                timing = value.strip()
            elif key == "retry-after":
                retry = value.strip()
            elif key == "connection" and value.strip().lower() == "close":
                close = True
        body = await self.reader.readexactly(length) if length else b""
        if close:
            await self.close()
        if retry:
            body = b"(Retry-After: " + retry.encode() + b") " + body
        return status, body, timing

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def parse_timing(header: str, into: dict[str, list[float]]) -> None:
    """Accumulate ``Server-Timing: name;dur=ms, ...`` values."""
    for part in header.split(","):
        name, _, dur = part.strip().partition(";dur=")
        if name and dur:
            into.setdefault(name, []).append(float(dur))


async def client(
    port: int,
    token: str,
    body_for,
    stop_at: float,
    latencies: list[float],
    errors: list[str],
    timings: dict[str, list[float]],
) -> None:
    conn = HttpConnection("127.0.0.1", port, token)
    try:
        while time.perf_counter() < stop_at:
            payload = json.dumps(body_for()).encode()
            t0 = time.perf_counter()
            try:
                status, body, timing = await conn.post_json("/api/simulations", payload)
                ok = status == 201
                parse_timing(timing, timings)
                if not ok:
                    errors.append(f"{status}: {body[:200]!r}")
            except (OSError, ConnectionError, asyncio.IncompleteReadError, ValueError) as exc:
                ok = False
                errors.append(f"{type(exc).__name__}: {exc}")
                await conn.close()
            if ok:
                latencies.append(time.perf_counter() - t0)
    finally:
        await conn.close()


async def run_load(port: int, token: str, clients: int, seconds: float, strategy: str, same_seed: bool):
    seeds = itertools.count(1)

    def body_for():
        return {
            "scenario": "hill-10deg",
            "calibration": "paper-default",
            "strategy": strategy,
            "seed": 0 if same_seed else next(seeds),
            "noise": True,
        }

    latencies: list[float] = []
    errors: list[str] = []
    timings: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    stop_at = t0 + seconds
    await asyncio.gather(*(client(port, token, body_for, stop_at, latencies, errors, timings) for _ in range(clients)))
    return latencies, errors, time.perf_counter() - t0, timings


def _proc_tree_cpu_s(root: int) -> dict[int, float]:
    """CPU seconds (user + system) of ``root`` and its descendants, from /proc (Linux)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats: dict[int, tuple[int, float]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        stats[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    tree, todo = {}, [root]
    while todo:
        pid = todo.pop()
        if pid in stats:
            tree[pid] = stats[pid][1]
            todo.extend(c for c, (ppid, _) in stats.items() if ppid == pid)
    return tree


def pct(values: list[float], q: float) -> float:
    return statistics.quantiles(values, n=100, method="inclusive")[q - 1] if len(values) > 1 else values[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument(
        "--workers",
        type=int,
        default=1,
        help="uvicorn worker processes (each has SHIFTCAL_SIM_PROCESSES simulation workers)",
    )
    ap.add_argument("--strategy", default="baseline", choices=["baseline", "adaptive"])
    ap.add_argument("--same-seed", action="store_true", help="post the identical request every time")
    ap.add_argument("--smoke", action="store_true", help="the tiny size CI runs: 2 clients, 2 s, goal not judged")
    args = ap.parse_args()
    warm_up_s = 2.0
    if args.smoke:
        args.clients, args.seconds, warm_up_s = 2, 2.0, 0.5

    with tempfile.TemporaryDirectory(prefix="shiftcal-bench-") as tmp:
        db = Path(tmp) / "bench.sqlite3"
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        proc, env = start_server(port, f"sqlite:///{db}", args.workers)
        try:
            wait_ready(base, proc, args.workers)
            token = api_token(env["SHIFTCAL_DATABASE_URL"], "load-bench", "engineer", "api_load bench")
            # short warm-up of the request path (connections, caches), not measured
            asyncio.run(run_load(port, token, args.clients, warm_up_s, args.strategy, args.same_seed))
            cpu0 = _proc_tree_cpu_s(proc.pid)
            own0 = os.times()
            latencies, errors, wall, timings = asyncio.run(
                run_load(port, token, args.clients, args.seconds, args.strategy, args.same_seed)
            )
            cpu1 = _proc_tree_cpu_s(proc.pid)
            own1 = os.times()
            server_cpu = sum(cpu1.get(p, 0.0) - cpu0.get(p, 0.0) for p in cpu1)
            client_cpu = (own1.user - own0.user) + (own1.system - own0.system)
            load1 = os.getloadavg()[0]
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        db_mb = sum(p.stat().st_size for p in Path(tmp).glob("bench.sqlite3*")) / 1e6

    n = len(latencies)
    print(
        f"POST /api/simulations hill-10deg {args.strategy}: {args.clients} clients, {args.seconds:g} s, "
        f"{args.workers} uvicorn worker(s), {'same seed' if args.same_seed else 'a new seed per request'}"
    )
    if n:
        ms = [v * 1e3 for v in latencies]
        print(f"  requests ok   {n}")
        print(f"  throughput    {n / wall:.1f} req/s")
        print(f"  latency p50   {pct(ms, 50):.1f} ms")
        print(f"  latency p95   {pct(ms, 95):.1f} ms")
        print(f"  latency p99   {pct(ms, 99):.1f} ms")
        print(f"  latency max   {max(ms):.1f} ms")
    if n:
        print(
            f"  CPU per request: server {server_cpu / n * 1e3:.1f} ms (all its processes), "
            f"load generator {client_cpu / n * 1e3:.1f} ms; {os.cpu_count()} cores, "
            f"load average {load1:.1f} at the end"
        )
        busy = (server_cpu + client_cpu) / (wall * (os.cpu_count() or 1))
        print(f"  this benchmark used {100 * busy:.0f} % of the machine's CPU during the run")
    if timings:
        parts = ", ".join(f"{k} {statistics.fmean(v):.1f}" for k, v in timings.items())
        print(f"  server-side mean ms: {parts}")
    print(f"  errors        {len(errors)}")
    for e in errors[:5]:
        print(f"    {e}")
    print(f"  database      {db_mb:.1f} MB after the run (incl. the {warm_up_s:g} s warm-up)")
    goal = bool(n) and pct([v * 1e3 for v in latencies], 95) <= 150.0 and not errors
    judged = "" if not args.smoke else " (not judged at the smoke size)"
    print(f"  goal p95 <= 150 ms and no errors: {'met' if goal else 'NOT met'}{judged}")
    if args.smoke:
        return 0 if n and not errors else 1
    return 0 if goal else 1


if __name__ == "__main__":
    raise SystemExit(main())
