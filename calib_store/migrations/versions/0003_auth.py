"""0003 auth: accounts, API tokens and sessions, OpenID Connect login states, the append-only hash-chained audit
log, and the deletion permit that lets an administrator's audited deletion remove released versions (the
frozen-delete triggers of 0001 are replaced by ones that check it).

Frozen: schema 3 as released (``calib_schema_migrations`` number 3 before Alembic).  Never edit this file.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"

_FROZEN = "a released calibration version is frozen"
_APPEND_ONLY = "the audit log is append-only"
_NO_PERMIT = "NOT EXISTS (SELECT 1 FROM auth_deletion_permit p WHERE p.calibration_id = OLD.calibration_id)"
_ROLES = "('viewer', 'engineer', 'releaser', 'admin')"

SQLITE = [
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
]

POSTGRESQL = [
    f"CREATE FUNCTION audit_raise_append_only() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN RAISE EXCEPTION "
    f"'{_APPEND_ONLY}'; END $$",
    "CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log "
    "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
    "CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log "
    "FOR EACH ROW EXECUTE FUNCTION audit_raise_append_only()",
    # the frozen-delete checks let an administrator's audited deletion (permit row) through
    "DROP TRIGGER calib_version_frozen_delete ON calib_version",
    "CREATE FUNCTION calib_version_check_frozen() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN IF "
    f"OLD.released_at IS NOT NULL AND {_NO_PERMIT} THEN RAISE EXCEPTION '{_FROZEN}'; END IF; RETURN OLD; END $$",
    "CREATE TRIGGER calib_version_frozen_delete BEFORE DELETE ON calib_version "
    "FOR EACH ROW EXECUTE FUNCTION calib_version_check_frozen()",
    "CREATE OR REPLACE FUNCTION calib_version_data_check_frozen() RETURNS trigger LANGUAGE plpgsql AS $$ "
    "BEGIN IF (SELECT released_at FROM calib_version v WHERE v.calibration_id = OLD.calibration_id "
    f"AND v.number = OLD.number) IS NOT NULL AND {_NO_PERMIT} THEN RAISE EXCEPTION '{_FROZEN}'; END IF; "
    "RETURN OLD; END $$",
]


def upgrade() -> None:
    op.create_table(
        "auth_user",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(), nullable=False),
        sa.Column("display_name", sa.String(), server_default="", nullable=False),
        sa.Column("role", sa.String(), nullable=False),
        sa.Column("password_hash", sa.String(), nullable=True),
        sa.Column("oidc_subject", sa.String(), nullable=True),
        sa.Column("disabled", sa.Integer(), server_default="0", nullable=False),
        sa.Column("created_at", sa.String(), nullable=False),
        sa.Column("updated_at", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
        sa.CheckConstraint(f"role IN {_ROLES}", name="ck_auth_user_role"),
        sa.UniqueConstraint("name"),
        sa.UniqueConstraint("oidc_subject"),
    )
    op.create_table(
        "auth_token",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(), nullable=False),
        sa.Column("token_hash", sa.String(), nullable=False),
        sa.Column("prefix", sa.String(), nullable=False),
        sa.Column("label", sa.String(), server_default="", nullable=False),
        sa.Column("scope", sa.String(), nullable=False),
        sa.Column("csrf_token", sa.String(), nullable=True),
        sa.Column("created_at", sa.String(), nullable=False),
        sa.Column("expires_at", sa.String(), nullable=False),
        sa.Column("last_used_at", sa.String(), nullable=True),
        sa.Column("revoked_at", sa.String(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
        sa.CheckConstraint("kind IN ('api', 'session')", name="ck_auth_token_kind"),
        sa.CheckConstraint(f"scope IN {_ROLES}", name="ck_auth_token_scope"),
        sa.ForeignKeyConstraint(["user_id"], ["auth_user.id"], ondelete="CASCADE"),
        sa.UniqueConstraint("token_hash"),
    )
    op.create_index("ix_auth_token_user", "auth_token", ["user_id", "kind"])
    op.create_table(
        "auth_oidc_state",
        sa.Column("state", sa.String(), nullable=False),
        sa.Column("nonce", sa.String(), nullable=False),
        sa.Column("code_verifier", sa.String(), nullable=False),
        sa.Column("created_at", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("state"),
    )
    op.create_table(
        "audit_log",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("at", sa.String(), nullable=False),
        sa.Column("actor", sa.String(), nullable=False),
        sa.Column("role", sa.String(), server_default="", nullable=False),
        sa.Column("action", sa.String(), nullable=False),
        sa.Column("target", sa.String(), server_default="", nullable=False),
        sa.Column("outcome", sa.String(), nullable=False),
        sa.Column("client", sa.String(), server_default="", nullable=False),
        sa.Column("content_hash", sa.String(), server_default="", nullable=False),
        sa.Column("details", sa.String(), server_default="{}", nullable=False),
        sa.Column("prev_hash", sa.String(), nullable=False),
        sa.Column("entry_hash", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("entry_hash"),
    )
    op.create_table(
        "auth_deletion_permit",
        sa.Column("calibration_id", sa.Integer(), autoincrement=False, nullable=False),
        sa.Column("reason", sa.String(), nullable=False),
        sa.Column("actor", sa.String(), nullable=False),
        sa.PrimaryKeyConstraint("calibration_id"),
    )
    for stmt in SQLITE if op.get_bind().dialect.name == "sqlite" else POSTGRESQL:
        op.execute(stmt)
