"""Engine and schema of the calibration store: SQLite (WAL, foreign keys) or PostgreSQL (psycopg 3).

Databases
---------
``sqlite:///path/file.sqlite3`` is the single-user default (``sqlite://`` an in-memory one for tests);
``postgresql+psycopg://user:password@host/db`` (or ``postgresql://``, which is mapped to psycopg 3) is the
team database.  The store's SQL is written against the SQLAlchemy tables of :mod:`calib_store.tables`, so
the same code runs on both; what differs is isolated here (transaction start, migration lock) and in the
trigger DDL of :mod:`calib_store.schema`.

Schema versioning
-----------------
The schema is a sequence of migrations (:data:`calib_store.schema.MIGRATIONS`: steps that create the
tables from ``tables.py`` plus their triggers; a migration may also be a SQL script).  Table
``calib_schema_migrations`` records which have run; :func:`init_db` applies the missing ones in order, each in
its own transaction, so a later release upgrades an existing database in place (``ALTER TABLE``, data
copies) without losing data.  Migrators are serialised by SQLite's write lock (``BEGIN IMMEDIATE``) or a
PostgreSQL advisory lock.  A migration table of our own instead of alembic: the steps are short, reviewed and
tested here, there is no autogeneration or branching to manage, and the column definitions stay in one place
(``tables.py``).
"""

from __future__ import annotations

import importlib
import re
import sqlite3
import time
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import Column, Integer, MetaData, String, Table, event, inspect, select, text
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.pool import StaticPool
from sqlmodel import SQLModel, create_engine

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
"""Optional folder of extra SQL migrations ``NNNN_name.sql`` (after the built-in ones); usually absent."""
_MIGRATION_RE = re.compile(r"^(\d{4})_([A-Za-z0-9_]+)\.sql$")
_MIGRATIONS_TABLE = Table(
    "calib_schema_migrations",
    MetaData(),
    Column("version", Integer, primary_key=True, autoincrement=False),
    Column("name", String, nullable=False),
    Column("applied_at", String, nullable=False),
)
_PG_MIGRATION_LOCK = 0x5C_A1_1B  # advisory lock key of the migrators
#: Other SQLModel modules of calib_store whose tables :func:`init_db` creates (imported if present).
EXTRA_TABLE_MODULES = ("calib_store.runs",)


def normalise_url(url: str) -> str:
    """``postgresql://`` and ``postgres://`` mean psycopg 3 (``postgresql+psycopg://``); others unchanged."""
    u = make_url(url)
    if u.drivername in ("postgresql", "postgres"):
        u = u.set(drivername="postgresql+psycopg")
    return u.render_as_string(hide_password=False)


def is_sqlite(bind) -> bool:
    """Whether an engine, connection or session talks to SQLite."""
    return bind.dialect.name == "sqlite"


def make_engine(url: str = "sqlite://", *, echo: bool = False, busy_timeout_ms: int = 10_000) -> Engine:
    """An SQLAlchemy engine set up for the store.

    Parameters
    ----------
    url : str
        ``sqlite:///path/to/file.sqlite3`` (parent directory created if missing), ``sqlite://`` for an
        in-memory database shared by all sessions (``StaticPool``, for tests), or
        ``postgresql+psycopg://user:password@host:port/db``.
    busy_timeout_ms : int
        How long a writer waits for another writer's lock, in ms (SQLite: busy timeout; PostgreSQL:
        ``lock_timeout`` of a writer waiting for a calibration's row lock).

    SQLite connections get ``foreign_keys=ON``, ``journal_mode=WAL`` (file databases),
    ``synchronous=NORMAL`` and the busy timeout; transactions are begun explicitly (``BEGIN``) so that
    SQLite's locking, not the driver's implicit transactions, decides who writes first.  PostgreSQL
    connections are checked before use (``pool_pre_ping``) and run at READ COMMITTED; writers lock the row of
    their calibration, so writes to different calibrations never wait for each other.
    """
    url = normalise_url(url)
    u = make_url(url)
    kwargs: dict = {"echo": echo}
    if u.get_backend_name() == "postgresql":
        kwargs["pool_pre_ping"] = True
        kwargs["connect_args"] = {"options": f"-c lock_timeout={int(busy_timeout_ms)}"}
    if u.get_backend_name() == "sqlite":
        kwargs["connect_args"] = {"check_same_thread": False, "timeout": busy_timeout_ms / 1000}
        database = u.database or ""
        memory = database in ("", ":memory:")
        if memory:
            kwargs["poolclass"] = StaticPool
        else:
            Path(database).expanduser().parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(url, **kwargs)
    if u.get_backend_name() == "sqlite":

        @event.listens_for(engine, "connect")
        def _on_connect(dbapi_conn, _record):  # pragma: no cover - trivial
            dbapi_conn.isolation_level = None  # we emit BEGIN ourselves
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
            _set_wal(cur, busy_timeout_ms)
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()

        @event.listens_for(engine, "begin")
        def _on_begin(conn):  # pragma: no cover - trivial
            # execution option ``shiftcal_immediate=True``: take the write lock at BEGIN
            immediate = conn.get_execution_options().get("shiftcal_immediate", False)
            conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


def _set_wal(cur, busy_timeout_ms: int) -> None:
    """``PRAGMA journal_mode=WAL``, retried within the busy timeout: SQLite does not call the busy handler
    for a change of journal mode, so connections that open a fresh database together got "database is
    locked" at once (the mode is persistent: once one has set it, the others only read it)."""
    deadline = time.monotonic() + busy_timeout_ms / 1000.0
    pause_s = 0.005
    while True:
        try:
            cur.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() + pause_s > deadline:
                raise
            time.sleep(pause_s)
            pause_s = min(pause_s * 2.0, 0.1)


def _utcnow() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def available_migrations(directory: Path = MIGRATIONS_DIR) -> list[tuple]:
    """``(number, name, step)`` of the migrations, in order: the built-in steps of
    :mod:`calib_store.schema`, then SQL scripts ``NNNN_name.sql`` of ``directory`` if it exists."""
    from calib_store.schema import MIGRATIONS

    out: list[tuple] = list(MIGRATIONS)
    if directory.is_dir():
        for p in sorted(directory.iterdir()):
            m = _MIGRATION_RE.match(p.name)
            if m:
                out.append((int(m.group(1)), m.group(2), p.read_text(encoding="utf-8")))
    numbers = [n for n, _, _ in out]
    if numbers != list(range(1, len(numbers) + 1)):
        raise RuntimeError(f"migrations must be numbered 1..N without gaps: {numbers}")
    return out


def schema_version(engine: Engine) -> int:
    """Highest applied migration (0 for an empty database)."""
    with engine.connect() as conn:
        if not inspect(conn).has_table(_MIGRATIONS_TABLE.name):
            return 0
        from sqlalchemy import func

        return int(conn.execute(select(func.max(_MIGRATIONS_TABLE.c.version))).scalar() or 0)


def split_statements(sql: str) -> list[str]:
    """The complete SQL statements of a script (triggers with ``BEGIN ... END`` stay whole)."""
    out, buf = [], ""
    for ch in sql:
        buf += ch
        if ch == ";" and sqlite3.complete_statement(buf):
            if buf.strip(" \t\r\n;"):
                out.append(buf.strip())
            buf = ""
    if buf.strip() and not all(ln.strip().startswith("--") or not ln.strip() for ln in buf.splitlines()):
        raise ValueError(f"incomplete SQL statement at the end of a migration: {buf.strip()[:80]!r}")
    return out


def migrate(engine: Engine, migrations: Iterable[tuple] | None = None) -> list[int]:
    """Apply the missing migrations in order, each in its own transaction under the migration lock.

    A migration's step is a callable taking the SQLAlchemy connection, or a SQL script (on SQLite run
    statement by statement through the driver, so its errors are ``sqlite3`` errors).  The applied set is
    re-read under the lock (SQLite ``BEGIN IMMEDIATE``, PostgreSQL ``pg_advisory_xact_lock``), so two
    processes starting together apply each migration once; a failing migration is rolled back completely
    (DDL is transactional on both).  Returns the numbers applied.
    """
    migrations = list(available_migrations() if migrations is None else migrations)
    applied: list[int] = []
    tbl = _MIGRATIONS_TABLE
    with engine.connect() as conn:
        conn = conn.execution_options(shiftcal_immediate=True)
        if conn.in_transaction():
            conn.commit()

        def lock() -> None:
            if conn.dialect.name == "postgresql":
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})

        with conn.begin():
            lock()
            tbl.create(conn, checkfirst=True)
        for number, name, step in migrations:
            with conn.begin():
                lock()
                if conn.execute(select(tbl.c.version).where(tbl.c.version == number)).first() is not None:
                    continue
                if callable(step):
                    step(conn)
                elif is_sqlite(conn):
                    raw = conn.connection.driver_connection
                    if raw is None:
                        raise RuntimeError("the SQLite connection was closed during the migration")
                    for stmt in split_statements(step):
                        raw.execute(stmt)
                else:
                    conn.exec_driver_sql(step)
                conn.execute(tbl.insert().values(version=number, name=name, applied_at=_utcnow()))
            applied.append(number)
    return applied


def init_db(engine: Engine, migrations: Iterable[tuple[int, str, str]] | None = None) -> list[int]:
    """Create or upgrade the schema: store migrations, then tables of other calib_store modules.

    Other SQLModel tables (``calib_store.runs`` if present) are created with ``create_all`` (existing tables
    are left alone).  Returns the store migrations applied.
    """
    from calib_store import tables

    applied = migrate(engine, migrations)
    for mod in EXTRA_TABLE_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
    others = [t for name, t in SQLModel.metadata.tables.items() if name not in tables.STORE_TABLES]
    if others:
        # under the write lock, so that processes starting together do not race on CREATE TABLE
        with engine.connect() as conn:
            conn = conn.execution_options(shiftcal_immediate=True)
            with conn.begin():
                if conn.dialect.name == "postgresql":
                    conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})
                SQLModel.metadata.create_all(conn, tables=others)
    return applied
