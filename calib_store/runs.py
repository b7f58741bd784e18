"""Stored simulation runs and sweep jobs (tables of the REST API), and the compact trace encoding.

A run records everything needed to reproduce it exactly: the scenario (id, or the custom scenario as
JSON), the calibration name, version number and content hash, the strategy, the mass, the seed and the
noise flag.  Its trace is kept in a separate table (``simulation_trace``) so that listing runs never
loads trace blobs.

Trace encoding (``encode_trace`` / ``decode_trace``)
----------------------------------------------------
``b"SCT1"`` + 4-byte little-endian header length + JSON header + column payloads.  Each column is
compressed on its own (so a column selection only inflates what it needs) with LZ4 (``lz4.block``,
already a dependency of asammdf; zlib is read too), after byte-shuffling (all first bytes of the
samples, then all second bytes ...), which makes slowly varying signals compress several times better.
Where it is smaller, a column is stored as the wrapping difference of successive bit patterns
(``filter: "delta"``, lossless), and identical columns are stored once.  A 60 s hill run (6,000 samples ×
29 columns, 1.39 MB as float64) stores in about 110 kB and encodes in about 2 ms (zlib level 1 without
the delta filter: 155 kB, 3 ms).  Storage dtypes:

- ``t_s``: float64 (exact time stamps);
- integer-valued columns (gears, shift phase, flags): the smallest integer type holding them;
- every other float column: float32 (7 significant digits: far below sensor resolution).

So a stored trace is the simulator's output rounded to float32; two runs of the same request store
byte-identical traces.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from typing import Any

import lz4.block
import numpy as np
from sqlalchemy import Column, LargeBinary, insert, update
from sqlalchemy.engine import Engine
from sqlmodel import Field, Session, SQLModel, col, select

from calib_store.rows import inserted_id
from calib_store.tables import table_of

__all__ = [
    "get_run",
    "get_trace_blob",
    "list_runs",
    "SimulationRun",
    "SimulationTrace",
    "SweepJob",
    "encode_trace",
    "decode_trace",
    "trace_columns",
]

_MAGIC = b"SCT1"
_EXACT_COLUMNS = frozenset({"t_s"})


def _utcnow() -> datetime:
    return datetime.now(UTC)


class SimulationRun(SQLModel, table=True):
    """One simulation run, as requested through ``POST /api/simulations``."""

    __tablename__ = "simulation_run"

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=_utcnow, index=True)
    scenario_id: str | None = Field(default=None, index=True, description="built-in scenario id")
    custom_scenario_json: str | None = Field(default=None, description="custom scenario (JSON)")
    calibration: str = Field(index=True)
    version: int = Field(index=True)
    calibration_hash: str = Field(description="content hash of the calibration version used")
    strategy: str
    mass_kg: float | None = Field(default=None, description="requested mass, None = scenario default")
    seed: int
    noise: bool
    summary_json: str
    trace_bytes: int = Field(default=0, description="size of the stored trace blob in bytes")
    sim_version: str = Field(default="", description="shiftcal version that computed the run")
    created_by: str = Field(default="", description="the signed-in user who requested the run")


class SimulationTrace(SQLModel, table=True):
    """The encoded trace of a run (see ``encode_trace``)."""

    __tablename__ = "simulation_trace"

    run_id: int = Field(primary_key=True, foreign_key="simulation_run.id")
    blob: bytes = Field(sa_column=Column(LargeBinary, nullable=False))


class SweepJob(SQLModel, table=True):
    """A parameter sweep: its request, progress and, when done, its result grid."""

    __tablename__ = "sweep_job"

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = Field(default_factory=_utcnow)
    updated_at: datetime = Field(default_factory=_utcnow)
    status: str = Field(default="queued", description="queued | running | done | failed")
    done: int = 0
    total: int
    request_json: str
    result_json: str | None = None
    error: str | None = None
    owner_pid: int = Field(default=0, description="process running the sweep")


def list_runs(
    session,
    *,
    calibration: str | None = None,
    version: int | None = None,
    scenario: str | None = None,
    limit: int = 100,
    offset: int = 0,
) -> list[SimulationRun]:
    """Stored runs, newest first, optionally of one calibration, version or built-in scenario id."""
    from sqlmodel import col, select

    stmt = select(SimulationRun)
    if calibration is not None:
        stmt = stmt.where(SimulationRun.calibration == calibration)
    if version is not None:
        stmt = stmt.where(SimulationRun.version == version)
    if scenario is not None:
        stmt = stmt.where(SimulationRun.scenario_id == scenario)
    stmt = stmt.order_by(col(SimulationRun.id).desc()).offset(offset).limit(limit)
    return list(session.exec(stmt).all())


def get_run(session, run_id: int) -> SimulationRun:
    """Run ``run_id``; :class:`~calib_store.errors.NotFound` if unknown."""
    from calib_store.errors import NotFound

    run = session.get(SimulationRun, run_id)
    if run is None:
        raise NotFound(f"unknown simulation run {run_id}")
    return run


def get_trace_blob(session, run_id: int) -> bytes:
    """The encoded trace of run ``run_id``; :class:`~calib_store.errors.NotFound` if the run or trace is missing."""
    from calib_store.errors import NotFound

    get_run(session, run_id)
    row = session.get(SimulationTrace, run_id)
    if row is None:
        raise NotFound(f"simulation run {run_id} has no stored trace")
    return row.blob


_UINT: dict[int, np.dtype] = {1: np.dtype("<u1"), 2: np.dtype("<u2"), 4: np.dtype("<u4"), 8: np.dtype("<u8")}


def _shuffle(bits: np.ndarray) -> bytes:
    """Byte planes: all first bytes of the samples, then all second bytes..."""
    return bits.view(np.uint8).reshape(-1, bits.dtype.itemsize).T.tobytes() if bits.size else b""


_FILTER_MEMORY: dict[tuple[str, str], list] = {}
"""Per (column, dtype): [filter that won, encodes since both were last tried] (speeds up encoding)."""
_RETRY_EVERY = 32


def _compress(name: str, dtype: np.dtype, bits: np.ndarray) -> tuple[str, bytes]:
    """LZ4 of the byte planes, raw or delta-filtered, whichever is smaller.

    Both are tried for the first encodes of a column and then every ``_RETRY_EVERY`` encodes; in
    between the last winner is used (the choice only affects the blob size, never the decoded values).
    """

    def delta_of(b: np.ndarray) -> np.ndarray:
        d = b.copy()
        d[1:] -= b[:-1]  # wrapping difference of the bit patterns: lossless
        return d

    key = (name, dtype.str)
    memory = _FILTER_MEMORY.get(key)
    if memory is not None and memory[1] < _RETRY_EVERY:
        memory[1] += 1
        if memory[0] == "delta":
            return "delta", lz4.block.compress(_shuffle(delta_of(bits)), store_size=True)
        return "none", lz4.block.compress(_shuffle(bits), store_size=True)
    plain = lz4.block.compress(_shuffle(bits), store_size=True)
    diffed = lz4.block.compress(_shuffle(delta_of(bits)), store_size=True)
    choice = ("delta", diffed) if len(diffed) < len(plain) else ("none", plain)
    if len(_FILTER_MEMORY) > 4096:
        _FILTER_MEMORY.clear()
    _FILTER_MEMORY[key] = [choice[0], 0]
    return choice


def _integer_valued(values: np.ndarray) -> bool:
    probe = values[:: max(1, values.size // 64)]  # cheap rejection of ordinary float signals first
    if not np.array_equal(probe, np.round(probe)):
        return False
    return bool(np.all(np.isfinite(values)) and np.array_equal(values, np.round(values)))


def _storage_dtype(name: str, values: np.ndarray) -> np.dtype:
    if values.dtype == np.bool_:
        return np.dtype(np.uint8)
    if name in _EXACT_COLUMNS:
        return np.dtype(np.float64)
    if np.issubdtype(values.dtype, np.integer) or (values.size and _integer_valued(values)):
        lo = float(values.min()) if values.size else 0.0
        hi = float(values.max()) if values.size else 0.0
        for dt in (np.int8, np.int16, np.int32):
            info = np.iinfo(dt)
            if info.min <= lo and hi <= info.max:
                return np.dtype(dt)
    return np.dtype(np.float32)


def encode_trace(trace: dict[str, np.ndarray]) -> bytes:
    """Encode a trace (column name → 1-D array, all of one length) into a compact blob.

    Parameters
    ----------
    trace : dict of str to numpy.ndarray
        Simulator trace; all columns must have the same length.

    Returns
    -------
    bytes
        The blob (see the module docstring for the layout).
    """
    lengths = {name: np.asarray(v).shape for name, v in trace.items()}
    n_set = {s for s in lengths.values()}
    if len(n_set) > 1:
        raise ValueError(f"trace columns differ in shape: {lengths}")
    header: list[dict] = []
    payloads: list[bytes] = []
    seen: dict[bytes, dict] = {}
    offset = 0
    for name, raw in trace.items():
        values = np.asarray(raw)
        if values.ndim != 1:
            raise ValueError(f"trace column {name!r} is not one-dimensional (shape {values.shape})")
        dtype = _storage_dtype(name, values)
        arr = np.ascontiguousarray(values.astype(dtype.newbyteorder("<"), copy=False))
        bits = arr.view(_UINT[dtype.itemsize])
        filt, comp = _compress(name, dtype, bits)
        entry = {"name": name, "dtype": dtype.str.lstrip("<|="), "n": int(arr.size), "codec": "lz4", "filter": filt}
        twin = seen.get(comp)
        if twin is not None and twin["dtype"] == entry["dtype"] and twin["filter"] == filt:
            entry |= {"offset": twin["offset"], "size": twin["size"]}  # identical column: stored once
        else:
            entry |= {"offset": offset, "size": len(comp)}
            seen[comp] = entry
            payloads.append(comp)
            offset += len(comp)
        header.append(entry)
    head = json.dumps(header, separators=(",", ":")).encode()
    return _MAGIC + struct.pack("<I", len(head)) + head + b"".join(payloads)


def _read_header(blob: bytes) -> tuple[list[dict], int]:
    if blob[:4] != _MAGIC:
        raise ValueError("not a ShiftCal trace blob (bad magic)")
    (hlen,) = struct.unpack("<I", blob[4:8])
    header = json.loads(blob[8 : 8 + hlen])
    return header, 8 + hlen


def trace_columns(blob: bytes) -> list[str]:
    """Names of the columns stored in ``blob``, in stored order."""
    header, _ = _read_header(blob)
    return [h["name"] for h in header]


def decode_trace(blob: bytes, columns: list[str] | None = None) -> dict[str, np.ndarray]:
    """Decode a blob written by ``encode_trace``.

    Parameters
    ----------
    blob : bytes
        Encoded trace.
    columns : list of str, optional
        Columns to decode (in that order); all when omitted.  Unknown names raise ``KeyError``.

    Returns
    -------
    dict of str to numpy.ndarray
        Columns in their storage dtype (float64 for ``t_s``, float32 or small ints otherwise).
    """
    header, base = _read_header(blob)
    by_name = {h["name"]: h for h in header}
    names = [h["name"] for h in header] if columns is None else list(columns)
    out: dict[str, np.ndarray] = {}
    for name in names:
        try:
            h = by_name[name]
        except KeyError:
            raise KeyError(f"trace has no column {name!r}") from None
        dtype = np.dtype(h["dtype"]).newbyteorder("<")
        start = base + h["offset"]
        chunk = blob[start : start + h["size"]]
        codec = h.get("codec", "zlib")
        if codec == "lz4":
            raw = lz4.block.decompress(chunk)
        elif codec == "zlib":
            raw = zlib.decompress(chunk)
        else:
            raise ValueError(f"trace column {name!r}: unknown codec {codec!r}")
        if h["n"] == 0:
            out[name] = np.zeros(0, dtype=dtype.newbyteorder("="))
            continue
        planes = np.frombuffer(raw, dtype=np.uint8).reshape(dtype.itemsize, h["n"])
        bits = np.ascontiguousarray(planes.T).view(_UINT[dtype.itemsize].newbyteorder("<")).reshape(h["n"])
        filt = h.get("filter", "none")
        if filt == "delta":
            bits = np.cumsum(bits, dtype=bits.dtype)  # wraps like the encoder's difference
        elif filt != "none":
            raise ValueError(f"trace column {name!r}: unknown filter {filt!r}")
        out[name] = bits.view(dtype).astype(dtype.newbyteorder("="))
    return out


def insert_run(engine: Engine, values: Mapping[str, Any], blob: bytes) -> int:
    """Store a run and its encoded trace in one transaction; the new run's id.

    Parameters
    ----------
    engine : sqlalchemy.engine.Engine
        The store's engine.
    values : mapping
        The columns of :class:`SimulationRun` but its id.
    blob : bytes
        The trace, as :func:`encode_trace` wrote it.
    """
    with engine.begin() as conn:
        run_id = inserted_id(conn.execute(insert(table_of(SimulationRun)).values(**values)))
        conn.execute(insert(table_of(SimulationTrace)).values(run_id=run_id, blob=blob))
    return run_id


# ------------------------------------------------------------------------------------------ sweep jobs


def create_sweep_job(engine: Engine, job: SweepJob) -> SweepJob:
    """Store a new sweep job; the stored row (with its id)."""
    with Session(engine) as session:
        session.add(job)
        session.commit()
        session.refresh(job)
    if job.id is None:
        raise RuntimeError("the database gave the new sweep job no id")
    return job


def list_sweep_jobs(engine: Engine, *, limit: int = 50, offset: int = 0) -> list[SweepJob]:
    """Sweep jobs, newest first (``limit`` of them from ``offset``)."""
    with Session(engine) as session:
        q = select(SweepJob).order_by(col(SweepJob.id).desc()).offset(offset).limit(limit)
        return list(session.exec(q).all())


def get_sweep_job(engine: Engine, job_id: int) -> SweepJob | None:
    """Sweep job ``job_id``, or None if unknown."""
    with Session(engine) as session:
        return session.get(SweepJob, job_id)


def fail_unfinished_sweep_jobs(engine: Engine, orphaned: Callable[[SweepJob], bool], error: str) -> int:
    """Mark the queued or running sweep jobs for which ``orphaned(job)`` holds as failed with ``error``; their
    number."""
    failed = 0
    with Session(engine) as session:
        jobs = session.exec(select(SweepJob).where(col(SweepJob.status).in_(["queued", "running"]))).all()
        for job in jobs:
            if orphaned(job):
                job.status = "failed"
                job.error = error
                job.updated_at = _utcnow()
                session.add(job)
                failed += 1
        session.commit()
    return failed


def update_sweep_job(engine, job_id: int, **fields) -> None:
    """Set ``fields`` of sweep job ``job_id`` in one UPDATE in its own transaction: it waits for SQLite's
    write lock (busy timeout), where a read followed by a write would fail at once if another writer (the
    audit log, a run) committed between."""
    with engine.begin() as conn:
        conn.execute(update(SweepJob).where(col(SweepJob.id) == job_id).values(**fields))
