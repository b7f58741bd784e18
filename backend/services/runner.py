"""Executing simulation runs off the event loop, with a bounded queue, and storing them.

A request is admitted only while fewer than ``max_queued_simulations`` runs are in flight in this
process; beyond that the API answers 503 with ``Retry-After`` (``QueueFull``).  Admitted runs execute
in a small thread pool (``sim_threads``): resolve the calibration version (cached), simulate, encode the
trace, insert the run — the event loop only awaits the future.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata

from fastapi import HTTPException
from sqlalchemy.engine import Engine
from sqlmodel import Session

from backend.services import scenarios as scen
from backend.services.calibrations import CalibrationResolver
from backend.services.schemas import CustomScenario, RunInfo, SimulationRequest
from calib_store.runs import SimulationRun, SimulationTrace, encode_trace

log = logging.getLogger("shiftcal.runner")


def package_version() -> str:
    """Installed ``shiftcal`` version (``0+unknown`` when running from a bare checkout)."""
    try:
        return metadata.version("shiftcal")
    except metadata.PackageNotFoundError:  # pragma: no cover - depends on installation
        return "0+unknown"


class QueueFull(Exception):
    """The simulation queue of this process is full."""

    def __init__(self, limit: int) -> None:
        super().__init__(f"simulation queue full ({limit} runs in flight); retry shortly")
        self.limit = limit


def simulate_fn():
    """``backend.sim.simulate``; 503 while the simulator is not installed."""
    try:
        from backend.sim import simulate
    except ImportError as exc:  # pragma: no cover - only while the simulator is being written
        raise HTTPException(503, f"simulator not available: {exc}") from exc
    return simulate


def call_simulate(scenario, *, strategy: str, mass_kg: float | None, seed: int, noise: bool, calibration):
    """Call the simulator, turning its input errors into HTTP errors (never a 500 for bad input)."""
    simulate = simulate_fn()
    try:
        return simulate(scenario, strategy=strategy, mass_kg=mass_kg, seed=seed, noise=noise,
                        calibration=calibration)
    except NotImplementedError as exc:
        raise HTTPException(501, f"strategy {strategy!r}: {exc or 'not implemented yet'}") from exc
    except (ValueError, KeyError) as exc:
        raise HTTPException(422, f"simulation rejected the request: {exc}") from exc


def run_info(run: SimulationRun) -> RunInfo:
    """The API view of a stored run."""
    scenario = run.scenario_id if run.scenario_id is not None else json.loads(run.custom_scenario_json or "{}")
    return RunInfo(
        id=run.id, created_at=run.created_at, scenario=scenario, calibration=run.calibration,
        version=run.version, calibration_hash=run.calibration_hash, strategy=run.strategy,
        mass_kg=run.mass_kg, seed=run.seed, noise=run.noise, trace_bytes=run.trace_bytes,
        summary=json.loads(run.summary_json),
    )


class SimulationService:
    """Runs simulations for the API.

    Parameters
    ----------
    engine : sqlalchemy.engine.Engine
        Database of runs and calibrations.
    max_queued : int
        Runs admitted at once in this process (in execution or waiting for a thread).
    threads : int
        Threads executing runs.
    """

    def __init__(self, engine: Engine, *, max_queued: int, threads: int,
                 resolver: CalibrationResolver | None = None) -> None:
        self.engine = engine
        self.max_queued = max_queued
        self.resolver = resolver or CalibrationResolver()
        self._executor = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix="shiftcal-sim")
        self._lock = threading.Lock()
        self._in_flight = 0
        self.version = package_version()
        self.simulator_state = "not started"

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

    async def submit(self, request: SimulationRequest) -> RunInfo:
        """Run ``request`` in the pool and return the stored run (raises ``QueueFull``)."""
        self._admit()
        try:
            return await asyncio.wrap_future(self._executor.submit(self.run_sync, request))
        finally:
            self._release()

    def run_sync(self, request: SimulationRequest) -> RunInfo:
        """Resolve, simulate, encode and store one run (blocking; called in the pool)."""
        scenario = scen.resolve(request.scenario)
        with Session(self.engine) as session:
            cal = self.resolver.resolve(session, request.calibration, request.version)
        result = call_simulate(scenario, strategy=request.strategy, mass_kg=request.mass_kg,
                               seed=request.seed, noise=request.noise, calibration=cal.tcu())
        blob = encode_trace(result.trace)
        custom = request.scenario if isinstance(request.scenario, CustomScenario) else None
        run = SimulationRun(
            scenario_id=None if custom is not None else request.scenario,
            custom_scenario_json=custom.model_dump_json() if custom is not None else None,
            calibration=cal.name, version=cal.version, calibration_hash=cal.content_hash,
            strategy=request.strategy, mass_kg=float(result.summary.get("mass_kg", request.mass_kg or 0.0)),
            seed=request.seed, noise=request.noise,
            summary_json=json.dumps(result.summary, allow_nan=False, default=_json_default),
            trace_bytes=len(blob), sim_version=self.version,
        )
        with Session(self.engine) as session:
            session.add(run)
            session.flush()
            session.add(SimulationTrace(run_id=run.id, blob=blob))
            session.commit()
            session.refresh(run)
            return run_info(run)

    def warm_up(self) -> None:
        """Run one short simulation so that the numba kernel is compiled/loaded (background thread)."""
        self.simulator_state = "warming"
        t0 = time.perf_counter()
        try:
            from backend.sim import scenarios, simulate

            sc = scenarios.list_scenarios()[0]
            simulate(sc, strategy="baseline", seed=0, noise=True)
        except Exception as exc:  # noqa: BLE001 - report, never crash the server
            self.simulator_state = f"unavailable: {type(exc).__name__}: {exc}"
            log.warning("simulator warm-up failed: %s", exc)
            return
        self.simulator_state = "ready"
        log.info("simulator warm in %.1f s", time.perf_counter() - t0)

    def shutdown(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)


def _json_default(obj):
    """JSON for numpy scalars and arrays left in a summary."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"summary value of type {type(obj).__name__} is not JSON serialisable")
