"""Parameter sweeps (masses × peak grades × strategies) in worker processes, with progress in the database.

``SweepManager.submit`` validates the references (scenario, calibration version) at once — so a bad
request fails with 404/422 before anything is queued — stores a ``SweepJob`` row and hands the job to a
dispatcher thread.  The dispatcher runs one sweep at a time on a ``ProcessPoolExecutor`` (``spawn``
context, ``sweep_workers`` processes), in chunks of cells; progress (``done``/``total``) is written to
the job row, so any server process can answer ``GET /api/sweeps/{id}`` and stream its events.
At most ``max_active_sweeps`` jobs are queued or running per process (503 beyond).
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import queue
import threading
import time
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy.engine import Engine
from sqlmodel import Session

from backend.services import scenarios as scen
from backend.services.calibrations import CalibrationResolver
from backend.services.errors import InvalidRequest, Unavailable, UnknownResource
from backend.services.schemas import SweepRequest
from backend.sim.hill_scaling import scaled_scenario
from calib_store.runs import (
    SweepJob,
    create_sweep_job,
    fail_unfinished_sweep_jobs,
    get_sweep_job,
    list_sweep_jobs,
    update_sweep_job,
)

log = logging.getLogger("shiftcal.sweeps")

_PROGRESS_WRITE_S = 0.2


class SweepQueueFull(Unavailable):
    """Too many sweeps queued or running in this process (503 with ``Retry-After: 5``)."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"sweep queue full ({limit} sweeps queued or running); retry later", retry_after_s=5)
        self.limit = limit


# ---------------------------------------------------------------- worker-process side


def _run_cells(
    scenario, dataset_json: str, dataset_hash: str, cells: list[tuple[str, float, float]], seed: int, noise: bool
) -> list[dict]:
    """Simulate ``cells`` (strategy, mass_kg, peak_grade_deg) in a worker process with the one cell runner
    (``backend.sim.sweep.run_cells``); the calibration is converted once per worker and version."""
    from backend.services.calibrations import worker_tcu
    from backend.sim.sweep import run_cells
    from backend.tcu.calibration import from_dataset
    from calib_store.model import Dataset

    tcu = worker_tcu(dataset_hash, lambda: from_dataset(Dataset.model_validate_json(dataset_json)))
    return run_cells(scenario, cells, seed, noise, tcu)


def _finish_cells(results: list[dict]) -> list[dict]:
    """The stored cells of a finished grid: time to climb filled in over the whole grid, curves dropped."""
    from backend.sim.sweep import fill_time_to_climb

    fill_time_to_climb(results)
    return [
        {
            "strategy": c["strategy"],
            "mass_kg": c["mass_kg"],
            "peak_grade_deg": c["peak_grade_deg"],
            "metrics": c["metrics"],
        }
        for c in results
    ]


# ---------------------------------------------------------------- server side
@dataclass
class _Pending:
    job_id: int
    scenario: object
    dataset_json: str
    dataset_hash: str
    cells: list[tuple[str, float, float]]
    seed: int
    noise: bool


def _now() -> datetime:
    return datetime.now(UTC)


def sweep_view(job: SweepJob) -> dict:
    """``SweepStatus`` dict of a job row."""
    req = json.loads(job.request_json)
    out = {
        "id": job.id,
        "status": job.status,
        "done": job.done,
        "total": job.total,
        "scenario": req["scenario"],
        "calibration": req["calibration"],
        "version": req.get("version"),
        "masses_kg": req["masses_kg"],
        "peak_grades_deg": req["peak_grades_deg"],
        "strategies": req["strategies"],
        "seed": req.get("seed", 0),
        "noise": req.get("noise", True),
        "error": job.error,
        "created_at": job.created_at,
        "updated_at": job.updated_at,
        "cells": None,
        "created_by": req.get("created_by") or "",
    }
    if job.status == "done" and job.result_json:
        out["cells"] = json.loads(job.result_json)
    return out


class SweepManager:
    """Queues sweeps and runs them in a process pool.

    Parameters
    ----------
    engine : Engine
        Database holding ``SweepJob`` rows.
    workers : int
        Worker processes; ``0`` runs the cells in the dispatcher thread (debugging only).
    max_active : int
        Sweeps queued or running in this process at most.
    """

    def __init__(
        self,
        engine: Engine,
        *,
        workers: int,
        max_active: int,
        resolver: CalibrationResolver | None = None,
        max_runs: int | None = None,
    ) -> None:
        self.engine = engine
        self.max_runs = max_runs
        self.workers = workers
        self.max_active = max_active
        self.resolver = resolver or CalibrationResolver()
        self._queue: queue.Queue[_Pending] = queue.Queue()
        self._active = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._pool: ProcessPoolExecutor | None = None
        self._thread = threading.Thread(target=self._loop, name="shiftcal-sweeps", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ API side
    def submit(self, req: SweepRequest, created_by: str = "") -> SweepJob:
        """Validate references, store the job (requested by ``created_by``) as ``queued`` and enqueue it
        (raises ``SweepQueueFull``)."""
        if self.max_runs is not None and req.total > self.max_runs:
            raise InvalidRequest(
                f"masses_kg × peak_grades_deg × strategies = {req.total} runs exceeds this "
                f"server's limit of {self.max_runs} runs per sweep"
            )
        base = scen.get_builtin(req.scenario)
        for deg in req.peak_grades_deg:
            try:
                scaled_scenario(base, deg)
            except ValueError as exc:
                raise InvalidRequest(f"peak_grades_deg: {exc}") from exc
        with Session(self.engine) as session:
            cal = self.resolver.resolve(session, req.calibration, req.version)
        cal.tcu()  # 422 now if this version cannot drive the TCU
        with self._lock:
            if self._active >= self.max_active:
                raise SweepQueueFull(self.max_active)
            self._active += 1
        try:
            stored = req.model_dump(mode="json") | {"version": cal.version, "created_by": created_by}
            job = create_sweep_job(
                self.engine, SweepJob(total=req.total, request_json=json.dumps(stored), owner_pid=os.getpid())
            )
            job_id = job.id
            if job_id is None:  # create_sweep_job checked it
                raise RuntimeError("sweep job without id")
            cells: list[tuple[str, float, float]] = [
                (s, float(m), float(g)) for s in req.strategies for m in req.masses_kg for g in req.peak_grades_deg
            ]
            self._queue.put(
                _Pending(job_id, base, cal.dataset.model_dump_json(), cal.content_hash, cells, req.seed, req.noise)
            )
            return job
        except BaseException:
            with self._lock:
                self._active -= 1
            raise

    def recent(self, *, limit: int = 50, offset: int = 0) -> list[SweepJob]:
        """The newest sweeps first (``limit`` of them from ``offset``)."""
        return list_sweep_jobs(self.engine, limit=limit, offset=offset)

    def get(self, job_id: int) -> SweepJob | None:
        return get_sweep_job(self.engine, job_id)

    def job(self, job_id: int) -> SweepJob:
        """Sweep ``job_id``; :class:`UnknownResource` if there is none."""
        job = self.get(job_id)
        if job is None:
            raise UnknownResource(f"unknown sweep {job_id}")
        return job

    # ------------------------------------------------------------ dispatcher
    def _update(self, job_id: int, **fields) -> None:
        # one UPDATE in its own transaction: it waits for SQLite's write lock (busy timeout), where a read
        # followed by a write would fail at once if another writer (the audit log, a run) committed between
        update_sweep_job(self.engine, job_id, **fields, updated_at=_now())

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            from backend.services.workers import die_with_parent

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                initializer=die_with_parent,
                initargs=(os.getpid(),),
                mp_context=multiprocessing.get_context("spawn"),
            )
        return self._pool

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                pending = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                self._run(pending)
            except Exception as exc:  # noqa: BLE001 - a failed sweep must not stop the dispatcher
                log.exception("sweep %s failed", pending.job_id)
                try:
                    self._update(pending.job_id, status="failed", error=f"{type(exc).__name__}: {exc}")
                except Exception:  # noqa: BLE001
                    log.exception("could not record the failure of sweep %s", pending.job_id)
            finally:
                with self._lock:
                    self._active -= 1

    def _run(self, p: _Pending) -> None:
        self._update(p.job_id, status="running", done=0)
        total = len(p.cells)
        n_workers = max(1, self.workers)
        chunk = max(1, min(25, total // (n_workers * 8) or 1))
        chunks = [p.cells[i : i + chunk] for i in range(0, total, chunk)]
        results: dict[int, list[dict]] = {}
        done = 0
        last_write = 0.0
        if self.workers <= 0:
            for i, c in enumerate(chunks):
                if self._stop.is_set():
                    raise RuntimeError("server stopped")
                results[i] = _run_cells(p.scenario, p.dataset_json, p.dataset_hash, c, p.seed, p.noise)
                done += len(c)
                if time.monotonic() - last_write > _PROGRESS_WRITE_S:
                    self._update(p.job_id, done=done)
                    last_write = time.monotonic()
        else:
            pool = self._get_pool()
            futures: dict[Future, int] = {
                pool.submit(_run_cells, p.scenario, p.dataset_json, p.dataset_hash, c, p.seed, p.noise): i
                for i, c in enumerate(chunks)
            }
            pending = set(futures)
            try:
                self._drain(futures, pending, chunks, results, p)
            except BrokenExecutor:
                self._pool = None  # a worker died: the next sweep gets a new pool
                pool.shutdown(wait=False, cancel_futures=True)
                raise RuntimeError("a sweep worker process died") from None
            finally:
                for f in pending:
                    f.cancel()
        cells = _finish_cells([cell for i in range(len(chunks)) for cell in results[i]])
        self._update(p.job_id, status="done", done=total, result_json=json.dumps(cells, allow_nan=False))

    def _drain(self, futures, pending, chunks, results, p: _Pending) -> None:
        done = 0
        last_write = 0.0
        while pending:
            finished, still = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            pending.clear()
            pending.update(still)
            if self._stop.is_set():
                raise RuntimeError("server stopped")
            for f in finished:
                results[futures[f]] = f.result()
                done += len(chunks[futures[f]])
            if finished and time.monotonic() - last_write > _PROGRESS_WRITE_S:
                self._update(p.job_id, done=done)
                last_write = time.monotonic()

    # ------------------------------------------------------------ lifecycle
    def fail_orphans(self) -> None:
        """Mark sweeps left queued/running by a process that no longer exists as failed."""
        fail_unfinished_sweep_jobs(
            self.engine,
            lambda job: job.owner_pid != os.getpid() and not _pid_alive(job.owner_pid),
            "the server process running this sweep stopped",
        )

    def shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        # anything still queued in this process will never run
        while True:
            try:
                p = self._queue.get_nowait()
            except queue.Empty:
                break
            try:
                self._update(p.job_id, status="failed", error="server stopped before the sweep ran")
            except Exception:  # noqa: BLE001
                log.exception("could not mark sweep %s failed", p.job_id)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
