"""Database backends for the tests: SQLite always, PostgreSQL when a server is reachable.

``SHIFTCAL_TEST_PG_URL`` (default ``postgresql://postgres:shiftcal@127.0.0.1:5432/postgres``, what
``.ci/run`` sets up) names a server and a maintenance database; each test process gets its own
database ``shiftcal_test_<worker>_<pid>`` on it, emptied before every test and dropped when the process's
session ends (:func:`drop_created`), so that two test runs sharing one server never touch each other's
data.  Without a reachable server the PostgreSQL cases skip, saying why.
"""

from __future__ import annotations

import functools
import os

import pytest
from sqlalchemy.engine import make_url

DEFAULT_PG_URL = "postgresql://postgres:shiftcal@127.0.0.1:5432/postgres"
BACKENDS = ["sqlite", "postgresql"]


def pg_admin_url() -> str:
    return os.environ.get("SHIFTCAL_TEST_PG_URL", DEFAULT_PG_URL)


@functools.cache
def pg_unavailable() -> str | None:
    """Why PostgreSQL cannot be used (None when it can)."""
    try:
        import psycopg
    except ImportError:
        return "psycopg is not installed (pip install 'psycopg[binary]')"
    url = make_url(pg_admin_url())
    try:
        with psycopg.connect(
            host=url.host,
            port=url.port or 5432,
            user=url.username,
            password=url.password,
            dbname=url.database or "postgres",
            connect_timeout=3,
        ):
            return None
    except Exception as exc:  # noqa: BLE001 - any failure means: no server for the tests
        return (
            f"no PostgreSQL server reachable at {url.render_as_string(hide_password=True)} "
            f"(set SHIFTCAL_TEST_PG_URL; .ci/run starts one): {str(exc).strip()[:200]}"
        )


_CREATED: set[str] = set()


def drop_created() -> None:
    """Drop the databases this process created (end of its test session; open connections are ended)."""
    if not _CREATED:
        return
    import psycopg

    admin = make_url(pg_admin_url())
    kw = dict(host=admin.host, port=admin.port or 5432, user=admin.username, password=admin.password)
    try:
        with psycopg.connect(dbname=admin.database or "postgres", autocommit=True, **kw) as conn:
            for name in sorted(_CREATED):
                conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
    except Exception:  # noqa: BLE001 - cleanup only: a server gone at the end must not fail the run
        pass
    _CREATED.clear()


def pg_test_url(worker: str = "main") -> str:
    """URL of this worker's test database (created if missing), emptied: a fresh ``public`` schema."""
    import psycopg

    reason = pg_unavailable()
    if reason:
        pytest.skip(reason)
    admin = make_url(pg_admin_url())
    name = f"shiftcal_test_{worker}_{os.getpid()}".replace("-", "_")
    kw = dict(host=admin.host, port=admin.port or 5432, user=admin.username, password=admin.password)
    with psycopg.connect(dbname=admin.database or "postgres", autocommit=True, **kw) as conn:
        if conn.execute("SELECT 1 FROM pg_database WHERE datname = %s", (name,)).fetchone() is None:
            conn.execute(f'CREATE DATABASE "{name}"')
        _CREATED.add(name)
    with psycopg.connect(dbname=name, autocommit=True, **kw) as conn:
        conn.execute("DROP SCHEMA IF EXISTS public CASCADE")
        conn.execute("CREATE SCHEMA public")
    return admin.set(drivername="postgresql+psycopg", database=name).render_as_string(hide_password=False)


def worker_id(request) -> str:
    return getattr(request.config, "workerinput", {}).get("workerid", "main")
