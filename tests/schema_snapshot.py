"""What a database's schema is, as far as reflection tells, to compare two databases; and the databases to compare.

:func:`describe` gives every table's columns (type, nullability, server default), primary key, foreign keys,
unique and check constraints and indexes (with their partial-index condition), and the triggers (SQLite: their
SQL; PostgreSQL: ``pg_get_triggerdef`` and the functions they call, ``pg_get_functiondef``), with whitespace
normalised and names sorted, so that two databases built by different paths (a new one upgraded to the head
revision, an old one upgraded in place, one built from the models) compare equal exactly when their schemas do.
Alembic's version table is left out (compared on its own by the tests).

:func:`build_from_models` makes the schema the code describes (``tables.py`` and ``runs.py`` through
``create_all``, the triggers of :mod:`calib_store.schema`); :func:`load_legacy` loads the frozen dump of the
release before Alembic (``tests/store/fixtures/legacy_schema3.*.sql``).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

from sqlalchemy import MetaData, inspect, text
from sqlalchemy.engine import Connection, Engine, make_url

FIXTURES = Path(__file__).resolve().parent / "store" / "fixtures"
LEGACY_SQLITE = FIXTURES / "legacy_schema3.sqlite.sql"
LEGACY_PG = FIXTURES / "legacy_schema3.pg.sql"


def _ws(sql: str | None) -> str:
    return " ".join((sql or "").split())


def _table(insp, name: str, dialect) -> dict[str, Any]:
    columns = {}
    for c in insp.get_columns(name):
        columns[c["name"]] = {
            "type": str(c["type"].compile(dialect=dialect)),
            "nullable": c["nullable"],
            "default": _ws(str(c["default"])) if c.get("default") is not None else None,
            "identity": c.get("identity"),
        }
    pk = insp.get_pk_constraint(name)
    return {
        "columns": columns,
        "primary_key": (pk.get("name"), tuple(pk["constrained_columns"])),
        "foreign_keys": sorted(
            (
                fk.get("name") or "",
                tuple(fk["constrained_columns"]),
                fk["referred_table"],
                tuple(fk["referred_columns"]),
                tuple(sorted((fk.get("options") or {}).items())),
            )
            for fk in insp.get_foreign_keys(name)
        ),
        "unique": sorted((u.get("name") or "", tuple(u["column_names"])) for u in insp.get_unique_constraints(name)),
        "checks": sorted((ck.get("name") or "", _ws(ck["sqltext"])) for ck in insp.get_check_constraints(name)),
        "indexes": sorted(
            (
                ix["name"] or "",
                tuple(str(c) for c in ix["column_names"]),
                bool(ix["unique"]),
                tuple(sorted((k, _ws(str(v))) for k, v in (ix.get("dialect_options") or {}).items() if "where" in k)),
                ix.get("duplicates_constraint") or "",
            )
            for ix in insp.get_indexes(name)
        ),
    }


def describe(bind: Engine | Connection, exclude: tuple[str, ...] = ("calib_alembic_version",)) -> dict[str, Any]:
    """The schema of the database behind ``bind`` (see the module's docstring)."""
    if isinstance(bind, Engine):
        with bind.connect() as conn:
            return describe(conn, exclude)
    conn = bind
    insp = inspect(conn)
    names = sorted(n for n in insp.get_table_names() if n not in exclude and not n.startswith("sqlite_"))
    out: dict[str, Any] = {"tables": {n: _table(insp, n, conn.dialect) for n in names}}
    if conn.dialect.name == "sqlite":
        rows = conn.exec_driver_sql("SELECT name, tbl_name, sql FROM sqlite_master WHERE type = 'trigger'")
        out["triggers"] = {r[0]: (r[1], _ws(r[2])) for r in rows}
    else:
        rows = conn.execute(
            text(
                "SELECT t.tgname, c.relname, pg_get_triggerdef(t.oid) FROM pg_trigger t "
                "JOIN pg_class c ON c.oid = t.tgrelid JOIN pg_namespace n ON n.oid = c.relnamespace "
                "WHERE NOT t.tgisinternal AND n.nspname = current_schema()"
            )
        )
        out["triggers"] = {r[0]: (r[1], _ws(r[2])) for r in rows}
        rows = conn.execute(
            text(
                "SELECT p.proname, pg_get_functiondef(p.oid) FROM pg_proc p "
                "JOIN pg_namespace n ON n.oid = p.pronamespace WHERE n.nspname = current_schema()"
            )
        )
        out["functions"] = {r[0]: _ws(r[1]) for r in rows}
        rows = conn.execute(
            text("SELECT sequence_name FROM information_schema.sequences WHERE sequence_schema = current_schema()")
        )
        out["sequences"] = sorted(r[0] for r in rows)
    return out


def differences(a: dict[str, Any], b: dict[str, Any], names: tuple[str, str] = ("a", "b")) -> list[str]:
    """What differs between two :func:`describe` results, one line per difference (empty: the same)."""
    out: list[str] = []

    def walk(x: Any, y: Any, path: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for k in sorted(set(x) | set(y), key=str):
                if k not in x:
                    out.append(f"{path}/{k}: only in {names[1]}: {y[k]!r}")
                elif k not in y:
                    out.append(f"{path}/{k}: only in {names[0]}: {x[k]!r}")
                else:
                    walk(x[k], y[k], f"{path}/{k}")
        elif x != y:
            out.append(f"{path}: {names[0]} {x!r} != {names[1]} {y!r}")

    walk(a, b, "")
    return out


def model_metadata() -> MetaData:
    """A copy of the models' metadata: the store's tables and the run tables (tests may add to it)."""
    from sqlmodel import SQLModel

    import calib_store.runs  # noqa: F401  (its tables)
    from calib_store import tables  # noqa: F401

    md = MetaData()
    for t in SQLModel.metadata.sorted_tables:
        t.to_metadata(md)
    return md


def build_from_models(engine: Engine, metadata: MetaData | None = None) -> None:
    """The schema the code describes, built in an empty database: ``create_all`` and the head triggers."""
    from calib_store.schema import triggers

    md = metadata if metadata is not None else model_metadata()
    with engine.begin() as conn:
        md.create_all(conn)
        for stmt in triggers(conn.dialect.name):
            conn.exec_driver_sql(stmt)


def load_legacy(url: str) -> None:
    """Load the frozen database of the release before Alembic into the empty database ``url``."""
    u = make_url(url)
    if u.get_backend_name() == "sqlite":
        with sqlite3.connect(u.database or "") as con:
            con.executescript(LEGACY_SQLITE.read_text(encoding="utf-8"))
        return
    import psycopg

    # a connection of its own: the dump empties the session's search_path
    with psycopg.connect(
        host=u.host, port=u.port or 5432, user=u.username, password=u.password, dbname=u.database
    ) as con:
        con.execute(LEGACY_PG.read_text(encoding="utf-8"))  # type: ignore[arg-type]  # a trusted script
