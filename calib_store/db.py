"""Engine and schema of the calibration store: SQLite (WAL, foreign keys) or PostgreSQL (psycopg 3).

Databases
---------
``sqlite:///path/file.sqlite3`` is the single-user default (``sqlite://`` an in-memory one for tests);
``postgresql+psycopg://user:password@host/db`` (or ``postgresql://``, which is mapped to psycopg 3) is the
team database.  The store's SQL is written against the SQLAlchemy tables of :mod:`calib_store.tables`, so
the same code runs on both; what differs is isolated here (transaction start, migration lock), in the
trigger DDL and in the migrations.

Schema migrations (Alembic)
---------------------------
The schema is built and upgraded only by the revisions of ``calib_store/migrations/versions/`` (``0001``,
``0002`` ... in one line), Alembic scripts that are *frozen*: each spells out its DDL (Alembic operations,
trigger SQL per dialect) as of the release that shipped it and never reads ``tables.py``, so a column added
to a model together with a revision that adds it cannot collide on a new database, and an old database takes
the path that was shipped.  ``tables.py`` (with the triggers of :mod:`calib_store.schema`) is the schema the
code expects; ``tests/store/test_migrations.py`` checks that a new database upgraded to the head revision has
exactly that schema, and that a database of the release before Alembic upgrades to the same one.

:func:`upgrade` (:func:`init_db` at the server's start, ``shiftcal db upgrade`` from the shell) applies the
missing revisions in order, each in its own transaction, serialised across processes: each transaction takes
SQLite's write lock (``BEGIN IMMEDIATE``) or a PostgreSQL advisory lock, then re-reads the current revision
(table ``calib_alembic_version``), so processes starting together apply every revision once; a failing
revision is rolled back whole (DDL is transactional on both).  On SQLite the revisions run with foreign keys
off (what SQLite asks for when a table is rebuilt, so that a rebuilt parent does not cascade-delete its
children) and ``PRAGMA foreign_key_check`` must find nothing before a revision commits.  Upgrades go forward
only: there are no downgrades (keep a backup of the database before a release upgrade).

Databases of the releases before Alembic record their schema as numbers 1..3 in ``calib_schema_migrations``;
built by those releases' migrations 1..3, they are what revisions ``0001``..``0003`` build.  The first
:func:`upgrade` stamps such a database with the revision of its highest number and drops the old table, in one
transaction under the lock, then applies the revisions after it.

Why Alembic and not migrations of our own: it is the well-kept standard for SQLAlchemy, its operations
(``op.add_column``, ``op.batch_alter_table`` for SQLite's table rebuilds, ``op.create_index`` with partial
indexes) compile per dialect, and it keeps the revision graph and the version table.  It is used
programmatically: no ``alembic.ini`` and no ``env.py``; this module loads the scripts (Alembic's
``ScriptDirectory``), runs each revision's ``upgrade()`` through ``Operations`` on our own connection and
transaction, and stamps it (``MigrationContext.stamp``), so that the locking and the one-transaction-per-
revision rule stay ours.  The scripts ship inside the package (``calib_store.migrations``).
"""

from __future__ import annotations

import logging
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from alembic.operations import Operations
from alembic.runtime.migration import MigrationContext
from alembic.script import Script, ScriptDirectory
from sqlalchemy import event, inspect, text
from sqlalchemy.engine import Connection, Engine, make_url
from sqlalchemy.pool import StaticPool
from sqlmodel import create_engine

log = logging.getLogger(__name__)

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
"""Alembic's script directory of the store: revisions in ``versions/``."""
VERSION_TABLE = "calib_alembic_version"
"""Alembic's version table (one row: the current revision)."""
LEGACY_TABLE = "calib_schema_migrations"
"""The table of applied migration numbers of the releases before Alembic."""
LEGACY_REVISIONS = {1: "0001", 2: "0002", 3: "0003"}
"""Migration number of the releases before Alembic → the revision that builds the same schema."""
_PG_MIGRATION_LOCK = 0x5C_A1_1B  # advisory lock key of the migrators


class SchemaError(RuntimeError):
    """The database's schema record cannot be upgraded by this release (newer, unknown or inconsistent)."""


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


# ---------------------------------------------------------------------------------------------- migrations


def script_directory(location: str | Path | None = None) -> ScriptDirectory:
    """Alembic's view of the revision scripts in ``location`` (default: the store's, :data:`MIGRATIONS_DIR`)."""
    return ScriptDirectory(str(location or MIGRATIONS_DIR))


def revisions(location: str | Path | None = None) -> list[Script]:
    """The revisions, oldest first; :class:`SchemaError` unless they form one line ``0001``, ``0002`` ..."""
    scripts = list(reversed(list(script_directory(location).walk_revisions())))
    for i, s in enumerate(scripts):
        want = f"{i + 1:04d}"
        down = None if i == 0 else scripts[i - 1].revision
        if s.revision != want or s.down_revision != down:
            raise SchemaError(
                f"migration {s.path}: revision {s.revision!r} after {s.down_revision!r}; the revisions must be "
                f"numbered 0001, 0002 ... in one line (expected {want!r} after {down!r})"
            )
    return scripts


def revision_title(script: Script) -> str:
    """A revision's number and name, from its file name (``"0003 auth"`` for ``0003_auth.py``)."""
    stem = Path(script.path).stem
    return f"{script.revision} {stem.split('_', 1)[1]}" if "_" in stem else script.revision


def head_revision(location: str | Path | None = None) -> str:
    """The newest revision of the scripts."""
    return revisions(location)[-1].revision


@dataclass(frozen=True)
class SchemaState:
    """Where a database's schema stands.

    Attributes
    ----------
    revision : str or None
        Its revision (None: an empty database); for a database of the releases before Alembic, the revision
        that its highest legacy number maps to.
    head : str
        The newest revision of this release.
    legacy : int or None
        The highest number in ``calib_schema_migrations`` when the database has not been upgraded since the
        releases before Alembic.
    """

    revision: str | None
    head: str
    legacy: int | None = None

    @property
    def at_head(self) -> bool:
        return self.revision == self.head and self.legacy is None


def _context(conn: Connection) -> MigrationContext:
    return MigrationContext.configure(connection=conn, opts={"version_table": VERSION_TABLE})


def _legacy_number(conn: Connection) -> int | None:
    """The highest legacy migration number (0 for an empty table), None without the table;
    :class:`SchemaError` for numbers other than 1..n with n a known one."""
    if not inspect(conn).has_table(LEGACY_TABLE):
        return None
    numbers = sorted(int(r[0]) for r in conn.execute(text(f"SELECT version FROM {LEGACY_TABLE}")))
    if numbers != list(range(1, len(numbers) + 1)) or (numbers and numbers[-1] not in LEGACY_REVISIONS):
        raise SchemaError(
            f"{LEGACY_TABLE} records the migrations {numbers}; this release upgrades databases that applied "
            f"1..n with n in {sorted(LEGACY_REVISIONS)}"
        )
    return numbers[-1] if numbers else 0


def _current(conn: Connection, ids: list[str]) -> int:
    """Index in ``ids`` of the database's revision (-1: none); :class:`SchemaError` for an unknown one."""
    heads = _context(conn).get_current_heads()
    if not heads:
        return -1
    if len(heads) > 1 or heads[0] not in ids:
        raise SchemaError(
            f"the database is at schema revision {', '.join(heads)}, which this release of ShiftCal does not know "
            f"(its newest is {ids[-1]}): it was upgraded by a newer release; run that release, or restore a backup"
        )
    return ids.index(heads[0])


def schema_state(engine: Engine, location: str | Path | None = None) -> SchemaState:
    """Where the database's schema stands (read only: a database of an earlier release is not changed)."""
    head = head_revision(location)
    ids = [s.revision for s in revisions(location)]
    with engine.connect() as conn:
        if inspect(conn).has_table(VERSION_TABLE):
            i = _current(conn, ids)
            return SchemaState(ids[i] if i >= 0 else None, head)
        legacy = _legacy_number(conn)
        if legacy:
            return SchemaState(LEGACY_REVISIONS[legacy], head, legacy)
        return SchemaState(None, head)


def current_revision(engine: Engine, location: str | Path | None = None) -> str | None:
    """The database's schema revision (None: empty); see :func:`schema_state`."""
    return schema_state(engine, location).revision


def _lock(conn: Connection) -> None:
    """The migrators' lock, for the rest of the transaction (SQLite: ``BEGIN IMMEDIATE`` took it already)."""
    if conn.dialect.name == "postgresql":
        conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})


def _adopt_legacy(conn: Connection, scripts: ScriptDirectory) -> None:
    """A database of the releases before Alembic: stamp the revision of its legacy number, drop the old table."""
    insp = inspect(conn)
    if insp.has_table(VERSION_TABLE):
        return
    legacy = _legacy_number(conn)
    if legacy is None:
        if insp.has_table("calib_calibration"):
            raise SchemaError(
                f"the database holds the store's tables but neither {VERSION_TABLE} nor {LEGACY_TABLE}: "
                "its schema revision is unknown, so it cannot be upgraded"
            )
        return
    if legacy:
        _context(conn).stamp(scripts, LEGACY_REVISIONS[legacy])
        log.info("schema: database of schema %s (before Alembic) stamped %s", legacy, LEGACY_REVISIONS[legacy])
    conn.execute(text(f"DROP TABLE {LEGACY_TABLE}"))


@contextmanager
def _sqlite_foreign_keys_off(conn: Connection) -> Iterator[None]:
    """SQLite: foreign keys off for the migrations (a pragma that works only outside a transaction)."""
    if not is_sqlite(conn):
        yield
        return
    raw = conn.connection.driver_connection
    if raw is None:
        raise RuntimeError("the SQLite connection was closed before the migrations")
    raw.execute("PRAGMA foreign_keys=OFF")
    try:
        yield
    finally:
        raw.execute("PRAGMA foreign_keys=ON")


def _check_foreign_keys(conn: Connection, revision: str) -> None:
    if is_sqlite(conn):
        bad = conn.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
        if bad:
            raise SchemaError(f"revision {revision} leaves rows whose foreign keys point nowhere: {bad[:5]}")


def upgrade(engine: Engine, target: str = "head", *, location: str | Path | None = None) -> list[str]:
    """Apply the missing revisions up to ``target`` in order, each in its own transaction under the migrators'
    lock; the revisions applied (``[]`` when the database was there already).

    Parameters
    ----------
    engine : Engine
        The store's engine (:func:`make_engine`).
    target : str
        ``"head"`` or a revision id (``"0003"``).
    location : str or Path, optional
        Another script directory (tests); default the store's.

    Raises
    ------
    SchemaError
        The database is at a revision these scripts do not know (a newer release's), or its schema record is
        inconsistent; nothing is changed.
    """
    scripts = script_directory(location)
    chain = revisions(location)
    ids = [s.revision for s in chain]
    stop = len(ids) - 1 if target == "head" else ids.index(target) if target in ids else None
    if stop is None:
        raise ValueError(f"unknown schema revision {target!r} (known: {', '.join(ids)})")
    applied: list[str] = []
    with engine.connect() as conn:
        # already there (every start but the first of a release): a read, no lock taken
        if inspect(conn).has_table(VERSION_TABLE) and _current(conn, ids) >= stop:
            return applied
        conn.commit()
        conn = conn.execution_options(shiftcal_immediate=True)
        with _sqlite_foreign_keys_off(conn):
            with conn.begin():
                _lock(conn)
                _adopt_legacy(conn, scripts)
            for i, script in enumerate(chain[: stop + 1]):
                with conn.begin():
                    _lock(conn)
                    if _current(conn, ids) >= i:
                        continue  # applied before, or by another process while this one waited for the lock
                    t0 = time.perf_counter()
                    ctx = _context(conn)
                    with Operations.context(ctx):
                        script.module.upgrade()
                    ctx.stamp(scripts, script.revision)
                    _check_foreign_keys(conn, script.revision)
                applied.append(script.revision)
                log.info("schema: applied %s (%.0f ms)", revision_title(script), 1000 * (time.perf_counter() - t0))
    return applied


def init_db(engine: Engine) -> list[str]:
    """Create or upgrade the schema to the head revision (:func:`upgrade`); the revisions applied."""
    return upgrade(engine)
