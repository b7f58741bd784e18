"""A small pool of simulation worker processes driven directly from the asyncio event loop.

Why not ``concurrent.futures.ProcessPoolExecutor``: it moves every task and every result through two
helper threads of the server process (queue feeder, result manager), each of which needs the GIL, and
under load those hand-offs made a tenth of the requests wait a second round.  Here each worker has its
own pipe; the event loop writes a task to an idle worker and is woken by ``loop.add_reader`` when the
result is there — no helper threads, FIFO hand-out of workers.  The pipes are used in blocking mode
(a worker is only written to when it waits for a task, and read from when its answer is arriving);
uvloop switches watched descriptors to non-blocking, so they are switched back before each use.

A worker that dies (killed, segfault) is noticed at once (end of file on its pipe): the request it was
running fails with ``WorkerDied`` and a fresh worker takes its place.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import multiprocessing
import os
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from typing import Any

log = logging.getLogger("shiftcal.workers")


MAX_EARLY_DEATHS = 3
"""Workers dying before they are ready this many times in a row: the pool stops respawning them."""


class WorkerDied(RuntimeError):
    """The worker process running a task exited before answering."""


def die_with_parent(parent_pid: int | None = None, *, poll_s: float = 1.0) -> None:
    """End this worker process when the server that started it dies, even by ``kill -9``.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``: immediate even
    while numba compiles with the GIL held; a worker holds nothing that needs cleaning up); everywhere a
    daemon thread also checks once a second whether the parent is still the one that started us, and
    ends the process if not.  Used as (part of) the initializer of every worker pool.
    """
    import signal
    import sys
    import threading
    import time

    parent = parent_pid if parent_pid is not None else os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(0)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, name="shiftcal-parent-watch", daemon=True).start()


def _worker_main(conn: Connection, initializer: Callable[[], None] | None, parent_pid: int | None = None) -> None:
    """Loop of a worker process: receive ``(fn, args)``, answer ``("ok", result)`` or ``("err", exc)``."""
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer()
    conn.send(("ready", os.getpid()))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        fn, args = task
        try:
            reply = ("ok", fn(*args))
        except BaseException as exc:  # noqa: BLE001 - every failure goes back to the caller
            reply = ("err", exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - e.g. an exception that cannot be pickled
            conn.send(("err", RuntimeError(f"{type(reply[1]).__name__}: {reply[1]} ({exc})")))


class _Worker:
    def __init__(self, process: BaseProcess, conn: Connection) -> None:
        self.process = process
        self.conn = conn
        self.future: asyncio.Future | None = None
        self.ready = False


class ProcessWorkerPool:
    """``n`` worker processes (``spawn``), each running ``initializer`` once at start.

    Must be started (``start``) and used from one event loop.
    """

    def __init__(self, n: int, *, initializer: Callable[[], None] | None = None) -> None:
        if n < 1:
            raise ValueError(f"a worker pool needs at least one process, got {n}")
        self.n = n
        self.initializer = initializer
        self._ctx = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []
        self._idle: deque[_Worker] = deque()
        self._waiters: deque[asyncio.Future] = deque()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._closed = False
        self._ready_event: asyncio.Event | None = None
        self._early_deaths = 0
        self.failure: str | None = None
        """Why the pool gave up starting workers (they died before becoming ready), else None."""

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Spawn the workers (call from the event loop)."""
        self._loop = asyncio.get_running_loop()
        self._ready_event = asyncio.Event()
        for _ in range(self.n):
            self._spawn()

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(
            target=_worker_main, args=(child, self.initializer, os.getpid()), daemon=True, name="shiftcal-sim-worker"
        )
        proc.start()
        child.close()
        worker = _Worker(proc, parent)
        self._workers.append(worker)
        assert self._loop is not None
        self._loop.add_reader(parent.fileno(), self._on_readable, worker)
        return worker

    @property
    def pids(self) -> list[int]:
        return [w.process.pid for w in self._workers if w.process.pid is not None]

    @property
    def busy(self) -> int:
        return sum(1 for w in self._workers if w.future is not None)

    def ready_event_set(self) -> bool:
        return self._ready_event is not None and self._ready_event.is_set()

    async def wait_ready(self) -> None:
        """Until every worker has run its initializer."""
        assert self._ready_event is not None
        await self._ready_event.wait()

    async def close(self) -> None:
        self._closed = True
        for waiter in self._waiters:
            if not waiter.done():
                waiter.set_exception(WorkerDied("the worker pool is shutting down"))
        for w in list(self._workers):
            self._forget(w)
            with contextlib.suppress(OSError, ValueError):
                w.conn.send(None)
        for w in list(self._workers):
            await asyncio.to_thread(w.process.join, 5)
            if w.process.is_alive():
                w.process.terminate()
            w.conn.close()
        self._workers.clear()

    # ------------------------------------------------------------------ tasks
    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Run ``fn(*args)`` in a worker (FIFO among waiting callers); its result or its exception."""
        if self._closed:
            raise WorkerDied("the worker pool is shut down")
        if self.failure is not None and not self._workers:
            raise WorkerDied(self.failure)
        assert self._loop is not None
        if self._idle:
            worker = self._idle.popleft()
        else:
            waiter = self._loop.create_future()
            self._waiters.append(waiter)
            try:
                worker = await waiter
            except asyncio.CancelledError:
                if waiter.done() and not waiter.cancelled() and waiter.exception() is None:
                    self._release(waiter.result())
                raise
        fut = self._loop.create_future()
        worker.future = fut
        try:
            os.set_blocking(worker.conn.fileno(), True)
            worker.conn.send((fn, args))
        except (OSError, ValueError) as exc:
            worker.future = None
            raise WorkerDied(f"could not send the task to worker {worker.process.pid}: {exc}") from exc
        try:
            return await fut
        finally:
            if worker.future is fut:
                worker.future = None
            if worker in self._workers:
                self._release(worker)

    def _release(self, worker: _Worker) -> None:
        while self._waiters:
            waiter = self._waiters.popleft()
            if not waiter.done():
                waiter.set_result(worker)
                return
        self._idle.append(worker)

    def _forget(self, worker: _Worker) -> None:
        assert self._loop is not None
        with contextlib.suppress(OSError, ValueError):
            self._loop.remove_reader(worker.conn.fileno())
        if worker in self._workers:
            self._workers.remove(worker)
        if worker in self._idle:
            self._idle.remove(worker)

    def _on_readable(self, worker: _Worker) -> None:
        try:
            os.set_blocking(worker.conn.fileno(), True)  # uvloop makes watched fds non-blocking
            message = worker.conn.recv()
        except (EOFError, OSError):
            self._on_death(worker)
            return
        kind = message[0]
        if kind == "ready":
            worker.ready = True
            self._release(worker)
            if self._ready_event is not None and all(w.ready for w in self._workers):
                self._ready_event.set()
            return
        fut, worker.future = worker.future, None
        if fut is None or fut.done():
            return
        if kind == "ok":
            fut.set_result(message[1])
        else:
            fut.set_exception(message[1])

    def _on_death(self, worker: _Worker) -> None:
        self._forget(worker)
        worker.process.join(0.5)
        code = worker.process.exitcode
        worker.conn.close()
        fut, worker.future = worker.future, None
        if fut is not None and not fut.done():
            fut.set_exception(WorkerDied(f"the simulation worker process died (exit code {code})"))
        if self._closed:
            return
        self._early_deaths = 0 if worker.ready else self._early_deaths + 1
        if self._early_deaths >= MAX_EARLY_DEATHS:
            self.failure = f"simulation workers exit before they are ready (last exit code {code}); see the server log"
            log.error("%s: giving up", self.failure)
            self._fail_waiters_if_no_workers()
            return
        log.error("simulation worker %s died (exit code %s); starting another", worker.process.pid, code)
        assert self._loop is not None
        self._loop.call_later(0.2 * self._early_deaths, self._respawn)

    def _respawn(self) -> None:
        if not self._closed and len(self._workers) < self.n:
            self._spawn()

    def _fail_waiters_if_no_workers(self) -> None:
        if self._workers:
            return
        while self._waiters:
            waiter = self._waiters.popleft()
            if not waiter.done():
                waiter.set_exception(WorkerDied(self.failure or "no simulation worker is running"))
