"""0002 shared_blobs: large parameters stored once by content, and which versions reference them.

Frozen: schema 2 as released (``calib_schema_migrations`` number 2 before Alembic).  Never edit this file.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"

_IMMUTABLE = "calibration versions are immutable"
_BLOB_IMMUTABLE = "stored parameter blobs are immutable"

SQLITE = [
    f"""CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob
BEGIN SELECT RAISE(ABORT, '{_BLOB_IMMUTABLE}'); END""",
    f"""CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref
BEGIN SELECT RAISE(ABORT, '{_IMMUTABLE}'); END""",
]

POSTGRESQL = [
    f"CREATE FUNCTION calib_raise_blob_immutable() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN RAISE EXCEPTION "
    f"'{_BLOB_IMMUTABLE}'; END $$",
    "CREATE TRIGGER calib_blob_immutable BEFORE UPDATE ON calib_blob "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_blob_immutable()",
    "CREATE TRIGGER calib_blob_ref_immutable BEFORE UPDATE ON calib_blob_ref "
    "FOR EACH ROW EXECUTE FUNCTION calib_raise_immutable()",
]


def upgrade() -> None:
    op.create_table(
        "calib_blob",
        sa.Column("hash", sa.String(), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.PrimaryKeyConstraint("hash"),
    )
    op.create_table(
        "calib_blob_ref",
        sa.Column("calibration_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("hash", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("calibration_id", "number", "hash"),
        sa.ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(["hash"], ["calib_blob.hash"]),
    )
    op.create_index("ix_calib_blob_ref_hash", "calib_blob_ref", ["hash"])
    for stmt in SQLITE if op.get_bind().dialect.name == "sqlite" else POSTGRESQL:
        op.execute(stmt)
