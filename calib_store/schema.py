"""The store's schema migrations, generated from :mod:`calib_store.tables` for the connected dialect.

Each migration creates the tables it introduced from the SQLModel metadata (so a column is declared once,
in ``tables.py``) and adds the immutability triggers, which the metadata cannot express and which are
written per dialect (SQLite ``RAISE(ABORT)``, PostgreSQL PL/pgSQL).  A later migration that alters a
table adds a step here (``ALTER TABLE`` written against the same ``Table`` objects, or a SQL script);
:func:`calib_store.db.migrate` runs the missing ones in order.

=====  ==============  =============================================================================
 no.   name            what
=====  ==============  =============================================================================
 1     initial         calibrations, immutable versions and their data, the per-version change index
 2     shared_blobs    large parameters stored once by content, and which versions reference them
 3     auth            accounts, API tokens and sessions, OpenID Connect login states, the append-only
                       hash-chained audit log, and the deletion permit that lets an administrator's
                       audited deletion remove released versions (the frozen-delete triggers check it)
=====  ==============  =============================================================================
"""

from __future__ import annotations

from collections.abc import Callable

from sqlalchemy.engine import Connection

from calib_store import tables as T

Migration = tuple[int, str, "str | Callable[[Connection], None]"]

_IMMUTABLE = "calibration versions are immutable"
_FROZEN = "a released calibration version is frozen"
_BLOB_IMMUTABLE = "stored parameter blobs are immutable"
_APPEND_ONLY = "the audit log is append-only"
_NO_PERMIT = "NOT EXISTS (SELECT 1 FROM auth_deletion_permit p WHERE p.calibration_id = OLD.calibration_id)"

_SQLITE_TRIGGERS = {
    1: [
        f"""CREATE TRIGGER calib_version_immutable
BEFORE UPDATE OF calibration_id, number, parent, author, message, created_at, content_hash ON calib_version
BEGIN SELECT RAISE(ABORT, '{_IMMUTABLE}'); END""",
        f"""CREATE TRIGGER calib_version_data_immutable BEFORE UPDATE ON calib_version_data
BEGIN SELECT RAISE(ABORT, '{_IMMUTABLE}'); END""",
        f"""CREATE TRIGGER calib_version_data_frozen_delete BEFORE DELETE ON calib_version_data
WHEN (SELECT released_at FROM calib_version v
      WHERE v.calibration_id = OLD.calibration_id AND v.number = OLD.number) IS NOT NULL
BEGIN SELECT RAISE(ABORT, '{_FROZEN}'); END""",
        f"""CREATE TRIGGER calib_change_immutable BEFORE UPDATE ON calib_change
BEGIN SELECT RAISE(ABORT, '{_IMMUTABLE}'); END""",
        f"""CREATE TRIGGER calib_version_release_once BEFORE UPDATE OF released_at, released_by ON calib_version
WHEN OLD.released_at IS NOT NULL
BEGIN SELECT RAISE(ABORT, '{_FROZEN}'); END""",
        f"""CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version
WHEN OLD.released_at IS NOT NULL
BEGIN SELECT RAISE(ABORT, '{_FROZEN}'); END""",
    ],
    2: [
        f"""CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob
BEGIN SELECT RAISE(ABORT, '{_BLOB_IMMUTABLE}'); END""",
        f"""CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref
BEGIN SELECT RAISE(ABORT, '{_IMMUTABLE}'); END""",
    ],
    3: [
        f"""CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, '{_APPEND_ONLY}'); END""",
        f"""CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, '{_APPEND_ONLY}'); END""",
        "DROP TRIGGER calib_version_frozen_delete",
        f"""CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version
WHEN OLD.released_at IS NOT NULL AND {_NO_PERMIT}
BEGIN SELECT RAISE(ABORT, '{_FROZEN}'); END""",
        "DROP TRIGGER calib_version_data_frozen_delete",
        f"""CREATE TRIGGER calib_version_data_frozen_delete BEFORE DELETE ON calib_version_data
WHEN (SELECT released_at FROM calib_version v
      WHERE v.calibration_id = OLD.calibration_id AND v.number = OLD.number) IS NOT NULL
     AND {_NO_PERMIT}
BEGIN SELECT RAISE(ABORT, '{_FROZEN}'); END""",
    ],
}


def _pg_raise(fn: str, message: str, when: str = "") -> str:
    body = f"RAISE EXCEPTION '{message}';"
    if when:
        body = f"IF {when} THEN {body} END IF; RETURN OLD;"
    return f"CREATE FUNCTION {fn}() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN {body} END $$"


_PG_TRIGGERS = {
    1: [
        _pg_raise("calib_raise_immutable", _IMMUTABLE),
        _pg_raise("calib_raise_frozen", _FROZEN),
        _pg_raise(
            "calib_version_data_check_frozen",
            _FROZEN,
            "(SELECT released_at FROM calib_version v WHERE v.calibration_id = OLD.calibration_id "
            "AND v.number = OLD.number) IS NOT NULL",
        ),
        "CREATE TRIGGER calib_version_immutable BEFORE UPDATE OF calibration_id, number, parent, author, "
        "message, created_at, content_hash ON calib_version FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
        "CREATE TRIGGER calib_version_data_immutable BEFORE UPDATE ON calib_version_data "
        "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
        "CREATE TRIGGER calib_version_data_frozen_delete BEFORE DELETE ON calib_version_data "
        "FOR EACH ROW EXECUTE FUNCTION calib_version_data_check_frozen()",
        "CREATE TRIGGER calib_change_immutable BEFORE UPDATE ON calib_change "
        "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
        "CREATE TRIGGER calib_version_release_once BEFORE UPDATE OF released_at, released_by ON calib_version "
        "FOR EACH ROW WHEN (OLD.released_at IS NOT NULL) EXECUTE FUNCTION calib_raise_frozen()",
        "CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version "
        "FOR EACH ROW WHEN (OLD.released_at IS NOT NULL) EXECUTE FUNCTION calib_raise_frozen()",
    ],
    2: [
        _pg_raise("calib_raise_blob_immutable", _BLOB_IMMUTABLE),
        "CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob "
        "FOR EACH ROW EXECUTE FUNCTION calib_raise_blob_immutable()",
        "CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref "
        "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
    ],
    3: [
        _pg_raise("audit_raise_append_only", _APPEND_ONLY),
        "CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log "
        "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
        "CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log "
        "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
        # the frozen-delete checks let an administrator's audited deletion (permit row) through
        "DROP TRIGGER calib_version_frozen_delete ON calib_version",
        _pg_raise("calib_version_check_frozen", _FROZEN, f"OLD.released_at IS NOT NULL AND {_NO_PERMIT}"),
        "CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version "
        "FOR EACH ROW EXECUTE FUNCTION calib_version_check_frozen()",
        "CREATE OR REPLACE FUNCTION calib_version_data_check_frozen() RETURNS trigger LANGUAGE plpgsql AS $$ "
        "BEGIN IF (SELECT released_at FROM calib_version v WHERE v.calibration_id = OLD.calibration_id "
        f"AND v.number = OLD.number) IS NOT NULL AND {_NO_PERMIT} THEN RAISE EXCEPTION '{_FROZEN}'; END IF; "
        "RETURN OLD; END $$",
    ],
}

_TABLES = {
    1: (T.CAL, T.VERSION, T.VERSION_DATA, T.CHANGE),
    2: (T.BLOB, T.BLOB_REF),
    3: (T.USER, T.TOKEN, T.OIDC_STATE, T.AUDIT, T.DELETION_PERMIT),
}


def triggers(number: int, dialect: str) -> list[str]:
    """The trigger DDL of migration ``number`` for ``dialect`` (``sqlite`` or ``postgresql``)."""
    by_dialect = {"sqlite": _SQLITE_TRIGGERS, "postgresql": _PG_TRIGGERS}
    if dialect not in by_dialect:
        raise RuntimeError(f"the calibration store supports SQLite and PostgreSQL, not {dialect!r}")
    return by_dialect[dialect].get(number, [])


def _step(number: int) -> Callable[[Connection], None]:
    def apply(conn: Connection) -> None:
        for table in _TABLES[number]:
            table.create(conn)  # with its indexes
        for stmt in triggers(number, conn.dialect.name):
            conn.exec_driver_sql(stmt)

    apply.__doc__ = f"migration {number}: tables {[t.name for t in _TABLES[number]]} and their triggers"
    return apply


MIGRATIONS: list[Migration] = [
    (1, "initial", _step(1)),
    (2, "shared_blobs", _step(2)),
    (3, "auth", _step(3)),
]
