"""Executing simulation runs off the event loop, with a bounded queue, and storing them.

A request is admitted only while fewer than ``max_queued_simulations`` runs are in flight in this
process; beyond that the API answers 503 with ``Retry-After`` (``QueueFull``).

The numba kernel holds the GIL, so simulations run in worker *processes* (``sim_processes``, ``spawn``
context, kernel warmed when each starts; see ``backend.services.workers``): a worker simulates and
encodes the trace and sends back the summary JSON and the trace blob.  The server process only
validates, resolves the calibration version (cached per version, converted once), and inserts the run
— one writer per database, serialised by a lock, so SQLite never makes writers sleep on each other.
With ``sim_processes = 0`` runs execute in threads of the server process (tests, debugging).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from importlib import metadata

from sqlalchemy.engine import Engine
from sqlmodel import Session

from backend.services import scenarios as scen
from backend.services.calibrations import CalibrationResolver
from backend.services.errors import InvalidRequest, Unavailable
from backend.services.schemas import CustomScenario, RunInfo, SimulationRequest, Strategy
from backend.services.workers import ProcessWorkerPool, WorkerDied
from calib_store.rows import retry_on_contention
from calib_store.runs import SimulationRun, encode_trace, insert_run

log = logging.getLogger("shiftcal.runner")


def package_version() -> str:
    """Installed ``shiftcal`` version (``0+unknown`` when running from a bare checkout); the one version helper."""
    try:
        return metadata.version("shiftcal")
    except metadata.PackageNotFoundError:  # pragma: no cover - depends on installation
        return "0+unknown"


class QueueFull(Unavailable):
    """The simulation queue of this process is full (503 with ``Retry-After: 1``)."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"simulation queue full ({limit} runs in flight); retry shortly", retry_after_s=1)
        self.limit = limit


def call_simulate(
    scenario, *, strategy: Strategy, mass_kg: float | None, seed: int, noise: bool, calibration, sensors=None
):
    """Call the simulator, turning its input errors into :class:`InvalidRequest` (never a 500 for bad input)."""
    from backend.sim import simulate

    try:
        return simulate(
            scenario,
            strategy=strategy,
            mass_kg=mass_kg,
            seed=seed,
            noise=noise,
            calibration=calibration,
            sensors=sensors,
        )
    except (ValueError, KeyError) as exc:
        raise InvalidRequest(f"simulation rejected the request: {exc}") from exc


# ---------------------------------------------------------------- worker side (process or thread)
def warm_worker() -> None:
    """Pool initializer: load the simulator and run one short simulation (numba compile/cache load)."""
    try:
        from backend.sim import scenarios, simulate

        simulate(scenarios.list_scenarios()[0], strategy="baseline", seed=0, noise=True)
    except Exception:  # noqa: BLE001 - a broken simulator is reported by the first real call
        log.exception("simulator warm-up in worker failed")


class PickledTcu:
    """A ``TcuCalibration`` pickled once per version, with the version's content hash as cache key."""

    __slots__ = ("key", "data")

    def __init__(self, key: str, data: bytes) -> None:
        self.key, self.data = key, data

    def __reduce__(self):
        return (PickledTcu, (self.key, self.data))


def simulate_and_encode(
    scenario, tcu, strategy: Strategy, mass_kg: float | None, seed: int, noise: bool, sensors=None
) -> tuple[str, bytes, float]:
    """Simulate and encode (runs in a worker); ``(summary JSON, trace blob, seconds)``.

    ``tcu`` is a ``TcuCalibration`` or a ``PickledTcu``, unpickled once per worker and version.
    """
    t0 = time.perf_counter()
    if isinstance(tcu, PickledTcu):
        import pickle

        from backend.services.calibrations import worker_tcu

        data = tcu.data
        tcu = worker_tcu(tcu.key, lambda: pickle.loads(data))
    result = call_simulate(
        scenario, strategy=strategy, mass_kg=mass_kg, seed=seed, noise=noise, calibration=tcu, sensors=sensors
    )
    summary = json.dumps(result.summary, allow_nan=False, default=json_default)
    return summary, encode_trace(result.trace), time.perf_counter() - t0


def run_info(run: SimulationRun) -> RunInfo:
    """The API view of a stored run."""
    if run.id is None:
        raise ValueError("run_info: the run is not stored (no id)")
    scenario = run.scenario_id if run.scenario_id is not None else json.loads(run.custom_scenario_json or "{}")
    return RunInfo(
        id=run.id,
        created_at=run.created_at,
        scenario=scenario,
        calibration=run.calibration,
        version=run.version,
        calibration_hash=run.calibration_hash,
        strategy=run.strategy,
        mass_kg=run.mass_kg,
        seed=run.seed,
        noise=run.noise,
        trace_bytes=run.trace_bytes,
        summary=json.loads(run.summary_json),
        created_by=run.created_by or "",
    )


class SimulationService:
    """Runs simulations for the API.

    Parameters
    ----------
    engine : sqlalchemy.engine.Engine
        Database of runs and calibrations.
    max_queued : int
        Runs admitted at once in this process (executing or waiting for a worker).
    processes : int
        Worker processes simulating; ``0``: threads of this process instead.
    threads : int
        Threads for the database work (and for simulating when ``processes == 0``).
    """

    def __init__(
        self,
        engine: Engine,
        *,
        max_queued: int,
        processes: int = 0,
        threads: int = 2,
        resolver: CalibrationResolver | None = None,
        max_steps: int | None = None,
    ) -> None:
        self.engine = engine
        self.max_steps = max_steps
        self.max_queued = max_queued
        self.resolver = resolver or CalibrationResolver()
        self._io = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="shiftcal-db")
        self.processes = processes
        self.threads = threads
        self._pool = ProcessWorkerPool(processes, initializer=warm_worker) if processes > 0 else None
        self._threads = (
            ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="shiftcal-sim")
            if processes == 0
            else None
        )
        self._ready_task: asyncio.Task | None = None
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._in_flight = 0
        self.version = package_version()
        self.simulator_state = "not started"

    async def start(self, *, warm_up: bool = True) -> None:
        """Start the worker processes (they warm the kernel as they start) or, in thread mode, warm here."""
        if self._pool is not None:
            self.simulator_state = "warming"
            pool = self._pool
            pool.start()

            async def track():
                while not pool.ready_event_set():
                    if pool.failure:
                        self.simulator_state = f"unavailable: {pool.failure}"
                        return
                    await asyncio.sleep(0.1)
                self.simulator_state = "ready"

            self._ready_task = asyncio.create_task(track())
        elif warm_up:
            threading.Thread(target=self.warm_up, name="shiftcal-warm-up", daemon=True).start()
        else:
            self.simulator_state = "cold"

    @property
    def worker_pids(self) -> list[int]:
        return self._pool.pids if self._pool is not None else []

    @property
    def in_flight(self) -> int:
        return self._in_flight

    def _admit(self) -> None:
        with self._lock:
            if self._in_flight >= self.max_queued:
                raise QueueFull(self.max_queued)
            self._in_flight += 1

    def _release(self) -> None:
        with self._lock:
            self._in_flight -= 1

    async def submit(self, request: SimulationRequest, created_by: str = "") -> tuple[RunInfo, dict[str, float]]:
        """Run ``request`` for user ``created_by`` and store it; the run and timings in ms (raises
        ``QueueFull``)."""
        self._admit()
        try:
            t0 = time.perf_counter()
            loop = asyncio.get_running_loop()
            scenario, cal = await loop.run_in_executor(self._io, self.prepare, request)
            t1 = time.perf_counter()
            sensors = request.sensors.params() if request.sensors is not None else None
            args = (scenario, request.strategy, request.mass_kg, request.seed, request.noise, sensors)
            if self._pool is not None:
                try:
                    summary, blob, sim_s = await self._pool.run(
                        simulate_and_encode, args[0], PickledTcu(cal.content_hash, cal.tcu_pickle()), *args[1:]
                    )
                except WorkerDied as exc:
                    raise Unavailable(f"{exc}; retry the request") from exc
            else:
                summary, blob, sim_s = await loop.run_in_executor(
                    self._threads, simulate_and_encode, args[0], cal.tcu(), *args[1:]
                )
            t2 = time.perf_counter()
            info = await loop.run_in_executor(self._io, self.store, request, cal, summary, blob, created_by)
            t3 = time.perf_counter()
        finally:
            self._release()
        return info, {
            "prepare": (t1 - t0) * 1e3,
            "sim": sim_s * 1e3,
            "queue": (t2 - t1 - sim_s) * 1e3,
            "store": (t3 - t2) * 1e3,
        }

    def prepare(self, request: SimulationRequest):
        """The simulator scenario and the exact calibration version of ``request`` (404/422 errors)."""
        scenario = scen.resolve(request.scenario)
        steps = scenario.n_steps
        if self.max_steps is not None and steps > self.max_steps:
            raise InvalidRequest(
                f"scenario: duration_s / dt_s = {steps} steps exceeds this server's limit of {self.max_steps} steps"
            )
        with Session(self.engine) as session:
            cal = self.resolver.resolve(session, request.calibration, request.version)
        cal.tcu()
        return scenario, cal

    def store(self, request: SimulationRequest, cal, summary_json: str, blob: bytes, created_by: str = "") -> RunInfo:
        """Insert the run and its trace in one transaction (one writer at a time in this process).

        A computed run is never lost to contention: a database locked by another writer (another process,
        a long import) is retried with growing pauses for about a minute before giving up.
        """
        custom = request.scenario if isinstance(request.scenario, CustomScenario) else None
        summary = json.loads(summary_json)
        values = {
            "created_at": datetime.now(UTC),
            "scenario_id": None if custom is not None else request.scenario,
            "custom_scenario_json": custom.model_dump_json() if custom is not None else None,
            "calibration": cal.name,
            "version": cal.version,
            "calibration_hash": cal.content_hash,
            "strategy": request.strategy,
            "mass_kg": float(summary.get("mass_kg", request.mass_kg or 0.0)),
            "seed": request.seed,
            "noise": request.noise,
            "summary_json": summary_json,
            "trace_bytes": len(blob),
            "sim_version": self.version,
            "created_by": created_by,
        }

        def write() -> int:
            with self._write_lock:
                return insert_run(self.engine, values, blob)

        run_id = retry_on_contention(write, attempts=40, first_wait_s=0.05)
        return RunInfo(
            id=run_id,
            created_at=values["created_at"],
            scenario=values["scenario_id"] if custom is None else json.loads(values["custom_scenario_json"]),
            calibration=cal.name,
            version=cal.version,
            calibration_hash=cal.content_hash,
            strategy=request.strategy,
            mass_kg=values["mass_kg"],
            seed=request.seed,
            noise=request.noise,
            trace_bytes=len(blob),
            summary=summary,
            created_by=created_by,
        )

    def warm_up(self) -> None:
        """Thread mode: run one short simulation in this process so that the kernel is compiled/loaded."""
        self.simulator_state = "warming"
        t0 = time.perf_counter()
        try:
            from backend.sim import scenarios, simulate

            simulate(scenarios.list_scenarios()[0], strategy="baseline", seed=0, noise=True)
        except Exception as exc:  # noqa: BLE001 - report, never crash the server
            self.simulator_state = f"unavailable: {type(exc).__name__}: {exc}"
            log.warning("simulator warm-up failed: %s", exc)
            return
        self.simulator_state = "ready"
        log.info("simulator warm in %.1f s", time.perf_counter() - t0)

    async def aclose(self) -> None:
        if self._ready_task is not None:
            self._ready_task.cancel()
        if self._pool is not None:
            await self._pool.close()
        if self._threads is not None:
            self._threads.shutdown(wait=True, cancel_futures=True)
        self._io.shutdown(wait=True, cancel_futures=True)


def json_default(obj):
    """JSON for numpy scalars and arrays left in a summary or a sweep result (the one JSON default)."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"summary value of type {type(obj).__name__} is not JSON serialisable")


_json_default = json_default  # former name
