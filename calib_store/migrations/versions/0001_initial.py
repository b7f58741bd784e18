"""0001 initial: calibrations, immutable versions and their data, the per-version change index.

Frozen: the tables and triggers of the store's schema 1 as released (``calib_schema_migrations`` number 1 of
the releases before Alembic).  Never edit this file; change the schema in a new revision.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None

_IMMUTABLE = "calibration versions are immutable"
_FROZEN = "a released calibration version is frozen"

SQLITE = [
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
]

POSTGRESQL = [
    f"CREATE FUNCTION calib_raise_immutable() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN RAISE EXCEPTION "
    f"'{_IMMUTABLE}'; END $$",
    f"CREATE FUNCTION calib_raise_frozen() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN RAISE EXCEPTION "
    f"'{_FROZEN}'; END $$",
    "CREATE FUNCTION calib_version_data_check_frozen() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN IF "
    "(SELECT released_at FROM calib_version v WHERE v.calibration_id = OLD.calibration_id "
    f"AND v.number = OLD.number) IS NOT NULL THEN RAISE EXCEPTION '{_FROZEN}'; END IF; RETURN OLD; END $$",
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
]


def upgrade() -> None:
    op.create_table(
        "calib_calibration",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(), nullable=False),
        sa.Column("description", sa.String(), nullable=False),
        sa.Column("created_at", sa.String(), nullable=False),
        sa.Column("updated_at", sa.String(), nullable=False),
        sa.Column("head_version", sa.Integer(), nullable=False),
        sa.Column("reference_version", sa.Integer(), nullable=True),
        sa.Column("version_count", sa.Integer(), nullable=False),
        sa.Column("last_author", sa.String(), nullable=False),
        sa.Column("last_message", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("name"),
    )
    op.create_table(
        "calib_version",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("calibration_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("parent", sa.Integer(), nullable=True),
        sa.Column("author", sa.String(), nullable=False),
        sa.Column("message", sa.String(), nullable=False),
        sa.Column("created_at", sa.String(), nullable=False),
        sa.Column("content_hash", sa.String(), nullable=False),
        sa.Column("released_at", sa.String(), nullable=True),
        sa.Column("released_by", sa.String(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("calibration_id", "number"),
        sa.CheckConstraint("number >= 1", name="ck_calib_version_number"),
        sa.ForeignKeyConstraint(["calibration_id"], ["calib_calibration.id"], ondelete="CASCADE"),
    )
    op.create_index(
        "ix_calib_version_released",
        "calib_version",
        ["calibration_id", "number"],
        sqlite_where=sa.text("released_at IS NOT NULL"),
        postgresql_where=sa.text("released_at IS NOT NULL"),
    )
    op.create_table(
        "calib_version_data",
        sa.Column("calibration_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.PrimaryKeyConstraint("calibration_id", "number"),
        sa.ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
    )
    op.create_table(
        "calib_change",
        sa.Column("calibration_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("parameter", sa.String(), nullable=False),
        sa.Column("change", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("calibration_id", "parameter", "number"),
        sa.ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
        sa.CheckConstraint("change IN ('added', 'changed', 'removed')", name="ck_calib_change_change"),
    )
    op.create_index("ix_calib_change_version", "calib_change", ["calibration_id", "number"])
    for stmt in SQLITE if op.get_bind().dialect.name == "sqlite" else POSTGRESQL:
        op.execute(stmt)
