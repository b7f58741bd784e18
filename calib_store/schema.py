"""The store's schema beyond its tables: the triggers the head revision has, per dialect.

:mod:`calib_store.tables` (with :mod:`calib_store.runs`) declares the tables, columns, constraints and indexes;
what SQLAlchemy's metadata cannot express — the immutability and append-only triggers (SQLite
``RAISE(ABORT)``, PostgreSQL PL/pgSQL functions) — is declared here, as the DDL that makes them on a new
database.  Neither declaration builds a database in use: that is the work of the frozen revisions of
``calib_store/migrations/versions`` (:func:`calib_store.db.upgrade`).  ``tests/store/test_migrations.py``
builds a database from the two declarations and checks that the revisions give exactly the same schema, so a
trigger changed here needs a revision that changes it (and the other way round).

- ``calib_version_immutable``: changing a version's identity, author, message, time or content hash;
- ``calib_version_data_immutable``, ``calib_change_immutable``, ``calib_blob_immutable``,
  ``calib_blob_ref_immutable``: changing a version's data, change index, blobs or blob references;
- ``calib_version_release_once``: releasing a version twice (or un-releasing it);
- ``calib_version_frozen_delete``, ``calib_version_data_frozen_delete``: deleting a released version or its
  data, unless an administrator's audited deletion holds the permit (``auth_deletion_permit``);
- ``audit_log_no_update``, ``audit_log_no_delete``: changing or deleting an audit entry.
"""

from __future__ import annotations

IMMUTABLE = "calibration versions are immutable"
FROZEN = "a released calibration version is frozen"
BLOB_IMMUTABLE = "stored parameter blobs are immutable"
APPEND_ONLY = "the audit log is append-only"
_NO_PERMIT = "NOT EXISTS (SELECT 1 FROM auth_deletion_permit p WHERE p.calibration_id = OLD.calibration_id)"

_SQLITE = [
    f"""CREATE TRIGGER calib_version_immutable
BEFORE UPDATE OF calibration_id, number, parent, author, message, created_at, content_hash ON calib_version
BEGIN SELECT RAISE(ABORT, '{IMMUTABLE}'); END""",
    f"""CREATE TRIGGER calib_version_data_immutable BEFORE UPDATE ON calib_version_data
BEGIN SELECT RAISE(ABORT, '{IMMUTABLE}'); END""",
    f"""CREATE TRIGGER calib_change_immutable BEFORE UPDATE ON calib_change
BEGIN SELECT RAISE(ABORT, '{IMMUTABLE}'); END""",
    f"""CREATE TRIGGER calib_version_release_once BEFORE UPDATE OF released_at, released_by ON calib_version
WHEN OLD.released_at IS NOT NULL
BEGIN SELECT RAISE(ABORT, '{FROZEN}'); END""",
    f"""CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version
WHEN OLD.released_at IS NOT NULL AND {_NO_PERMIT}
BEGIN SELECT RAISE(ABORT, '{FROZEN}'); END""",
    f"""CREATE TRIGGER calib_version_data_frozen_delete BEFORE DELETE ON calib_version_data
WHEN (SELECT released_at FROM calib_version v
      WHERE v.calibration_id = OLD.calibration_id AND v.number = OLD.number) IS NOT NULL
     AND {_NO_PERMIT}
BEGIN SELECT RAISE(ABORT, '{FROZEN}'); END""",
    f"""CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob
BEGIN SELECT RAISE(ABORT, '{BLOB_IMMUTABLE}'); END""",
    f"""CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref
BEGIN SELECT RAISE(ABORT, '{IMMUTABLE}'); END""",
    f"""CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, '{APPEND_ONLY}'); END""",
    f"""CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, '{APPEND_ONLY}'); END""",
]


def _pg_raise(fn: str, message: str, when: str = "") -> str:
    body = f"RAISE EXCEPTION '{message}';"
    if when:
        body = f"IF {when} THEN {body} END IF; RETURN OLD;"
    return f"CREATE FUNCTION {fn}() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN {body} END $$"


_PG = [
    _pg_raise("calib_raise_immutable", IMMUTABLE),
    _pg_raise("calib_raise_frozen", FROZEN),
    _pg_raise("calib_raise_blob_immutable", BLOB_IMMUTABLE),
    _pg_raise("audit_raise_append_only", APPEND_ONLY),
    _pg_raise("calib_version_check_frozen", FROZEN, f"OLD.released_at IS NOT NULL AND {_NO_PERMIT}"),
    _pg_raise(
        "calib_version_data_check_frozen",
        FROZEN,
        "(SELECT released_at FROM calib_version v WHERE v.calibration_id = OLD.calibration_id "
        f"AND v.number = OLD.number) IS NOT NULL AND {_NO_PERMIT}",
    ),
    "CREATE TRIGGER calib_version_immutable BEFORE UPDATE OF calibration_id, number, parent, author, "
    "message, created_at, content_hash ON calib_version FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
    "CREATE TRIGGER calib_version_data_immutable BEFORE UPDATE ON calib_version_data "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
    "CREATE TRIGGER calib_change_immutable BEFORE UPDATE ON calib_change "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
    "CREATE TRIGGER calib_version_release_once BEFORE UPDATE OF released_at, released_by ON calib_version "
    "FOR EACH ROW WHEN (OLD.released_at IS NOT NULL) EXECUTE FUNCTION calib_raise_frozen()",
    "CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version "
    "FOR EACH ROW EXECUTE FUNCTION calib_version_check_frozen()",
    "CREATE TRIGGER calib_version_data_frozen_delete BEFORE DELETE ON calib_version_data "
    "FOR EACH ROW EXECUTE FUNCTION calib_version_data_check_frozen()",
    "CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_blob_immutable()",
    "CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
    "CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log "
    "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
    "CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log "
    "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
]


def triggers(dialect: str) -> list[str]:
    """The DDL of the head schema's triggers (and their PostgreSQL functions) for ``dialect``."""
    by_dialect = {"sqlite": _SQLITE, "postgresql": _PG}
    if dialect not in by_dialect:
        raise RuntimeError(f"the calibration store supports SQLite and PostgreSQL, not {dialect!r}")
    return list(by_dialect[dialect])
