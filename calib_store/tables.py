"""SQLModel tables of the calibration store: the schema the code expects, in one place.

Queries (:mod:`calib_store.rows`, :mod:`calib_store.edits` ...) are written against these ``Table`` objects, so
no column name is spelled out in SQL text anywhere else.  These declarations do not build the database: the
frozen Alembic revisions of ``calib_store/migrations/versions`` do (:func:`calib_store.db.upgrade`).  A change
here (a column, an index, a constraint) comes with a new revision that makes it; ``tests/store/
test_migrations.py`` fails when a database upgraded to the head revision differs from these tables (with the
run tables of :mod:`calib_store.runs` and the triggers of :mod:`calib_store.schema`).
"""

from __future__ import annotations

from sqlalchemy import (
    CheckConstraint,
    Column,
    ForeignKeyConstraint,
    Index,
    LargeBinary,
    PrimaryKeyConstraint,
    Table,
    UniqueConstraint,
    text,
)
from sqlmodel import Field, SQLModel


class CalibrationRow(SQLModel, table=True):
    """A named calibration; head and reference are denormalised for fast listing."""

    __tablename__ = "calib_calibration"

    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(unique=True)
    description: str = ""
    created_at: str
    updated_at: str
    head_version: int = 0
    reference_version: int | None = None
    version_count: int = 0
    last_author: str = ""
    last_message: str = ""


class VersionRow(SQLModel, table=True):
    """One immutable version (its dataset is in :class:`VersionDataRow`)."""

    __tablename__ = "calib_version"
    __table_args__ = (
        UniqueConstraint("calibration_id", "number"),
        CheckConstraint("number >= 1", name="ck_calib_version_number"),
        # released versions of a calibration (few rows), for the listing cache
        Index(
            "ix_calib_version_released",
            "calibration_id",
            "number",
            sqlite_where=text("released_at IS NOT NULL"),
            postgresql_where=text("released_at IS NOT NULL"),
        ),
    )

    id: int | None = Field(default=None, primary_key=True)
    calibration_id: int = Field(foreign_key="calib_calibration.id", ondelete="CASCADE")
    number: int
    parent: int | None = None
    author: str
    message: str = ""
    created_at: str
    content_hash: str
    released_at: str | None = None
    released_by: str | None = None


class VersionDataRow(SQLModel, table=True):
    """The dataset of a version as zlib-compressed JSON (apart, so that version rows stay small)."""

    __tablename__ = "calib_version_data"
    __table_args__ = (
        ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
    )

    calibration_id: int = Field(primary_key=True)
    number: int = Field(primary_key=True)
    data: bytes = Field(sa_column=Column(LargeBinary, nullable=False))


class ChangeRow(SQLModel, table=True):
    """Index of the parameters a version changed against its parent (per-parameter history)."""

    __tablename__ = "calib_change"
    __table_args__ = (
        PrimaryKeyConstraint("calibration_id", "parameter", "number"),
        ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
        CheckConstraint("change IN ('added', 'changed', 'removed')", name="ck_calib_change_change"),
        Index("ix_calib_change_version", "calibration_id", "number"),
    )

    calibration_id: int = Field(primary_key=True)
    number: int = Field(primary_key=True)
    parameter: str = Field(primary_key=True)
    change: str


class BlobRow(SQLModel, table=True):
    """A large parameter stored once by content (SHA-256 of its JSON), zlib-compressed."""

    __tablename__ = "calib_blob"

    hash: str = Field(primary_key=True)
    data: bytes = Field(sa_column=Column(LargeBinary, nullable=False))


class BlobRefRow(SQLModel, table=True):
    """Which versions reference which blobs (a blob goes when no version references it any more)."""

    __tablename__ = "calib_blob_ref"
    __table_args__ = (
        ForeignKeyConstraint(
            ["calibration_id", "number"], ["calib_version.calibration_id", "calib_version.number"], ondelete="CASCADE"
        ),
        Index("ix_calib_blob_ref_hash", "hash"),
    )

    calibration_id: int = Field(primary_key=True)
    number: int = Field(primary_key=True)
    hash: str = Field(primary_key=True, foreign_key="calib_blob.hash")


# ------------------------------------------------------------------ accounts and the audit log (revision 0003)
# Secrets are never stored: passwords as argon2id hashes, tokens and sessions as the SHA-256 of the random
# token.  Timestamps are ISO 8601 text, as in the calibration tables.

_ROLES = "('viewer', 'engineer', 'releaser', 'admin')"


class UserRow(SQLModel, table=True):
    """An account."""

    __tablename__ = "auth_user"
    __table_args__ = (CheckConstraint(f"role IN {_ROLES}", name="ck_auth_user_role"),)

    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(unique=True)
    display_name: str = Field(default="", sa_column_kwargs={"server_default": ""})
    role: str
    password_hash: str | None = None  # argon2id; NULL for accounts that sign in only through OpenID Connect
    oidc_subject: str | None = Field(default=None, unique=True)  # "issuer|sub" of an OpenID Connect account
    disabled: int = Field(default=0, sa_column_kwargs={"server_default": "0"})
    created_at: str
    updated_at: str


class TokenRow(SQLModel, table=True):
    """A personal API token or a browser session (``kind``)."""

    __tablename__ = "auth_token"
    __table_args__ = (
        CheckConstraint("kind IN ('api', 'session')", name="ck_auth_token_kind"),
        CheckConstraint(f"scope IN {_ROLES}", name="ck_auth_token_scope"),
        Index("ix_auth_token_user", "user_id", "kind"),
    )

    id: int | None = Field(default=None, primary_key=True)
    user_id: int = Field(foreign_key="auth_user.id", ondelete="CASCADE")
    kind: str
    token_hash: str = Field(unique=True)  # SHA-256 (hex) of the token
    prefix: str  # first characters, to recognise a token in a list
    label: str = Field(default="", sa_column_kwargs={"server_default": ""})
    scope: str
    csrf_token: str | None = None  # sessions only: the value the X-CSRF-Token header must carry
    created_at: str
    expires_at: str
    last_used_at: str | None = None
    revoked_at: str | None = None


class OidcStateRow(SQLModel, table=True):
    """A pending OpenID Connect login (state, nonce, PKCE verifier)."""

    __tablename__ = "auth_oidc_state"

    state: str = Field(primary_key=True)
    nonce: str
    code_verifier: str
    created_at: str


class AuditRow(SQLModel, table=True):
    """The append-only audit log; each entry's hash is SHA-256 over the previous entry's hash and this
    entry's fields (see :mod:`calib_store.audit`)."""

    __tablename__ = "audit_log"
    __table_args__ = (
        # the listing of one actor's or one action's entries, newest first (revision 0005)
        Index("ix_audit_log_actor", "actor", "id"),
        Index("ix_audit_log_action", "action", "id"),
    )

    id: int | None = Field(default=None, primary_key=True)
    at: str
    actor: str
    role: str = Field(default="", sa_column_kwargs={"server_default": ""})
    action: str
    target: str = Field(default="", sa_column_kwargs={"server_default": ""})
    outcome: str
    client: str = Field(default="", sa_column_kwargs={"server_default": ""})
    content_hash: str = Field(default="", sa_column_kwargs={"server_default": ""})
    details: str = Field(default="{}", sa_column_kwargs={"server_default": "{}"})
    prev_hash: str
    entry_hash: str = Field(unique=True)


class DeletionPermitRow(SQLModel, table=True):
    """Held for the length of an administrator's deletion of a calibration with released versions (with a
    reason, audited): the frozen-delete triggers let that one deletion through."""

    __tablename__ = "auth_deletion_permit"

    calibration_id: int = Field(primary_key=True, sa_column_kwargs={"autoincrement": False})
    reason: str
    actor: str


STORE_TABLES = (
    "calib_calibration",
    "calib_version",
    "calib_version_data",
    "calib_change",
    "calib_blob",
    "calib_blob_ref",
    "auth_user",
    "auth_token",
    "auth_oidc_state",
    "audit_log",
    "auth_deletion_permit",
)


def table_of(row: type[SQLModel]) -> Table:
    """The SQLAlchemy ``Table`` of a table model (SQLModel sets ``__table__`` when the class is created, but does
    not declare it for type checkers; the table is looked up in the models' metadata by its name)."""
    name = row.__tablename__
    if not isinstance(name, str):
        raise TypeError(f"{row.__name__} has no table name")
    return SQLModel.metadata.tables[name]


CAL = table_of(CalibrationRow)
VERSION = table_of(VersionRow)
VERSION_DATA = table_of(VersionDataRow)
CHANGE = table_of(ChangeRow)
BLOB = table_of(BlobRow)
BLOB_REF = table_of(BlobRefRow)
USER = table_of(UserRow)
TOKEN = table_of(TokenRow)
OIDC_STATE = table_of(OidcStateRow)
AUDIT = table_of(AuditRow)
DELETION_PERMIT = table_of(DeletionPermitRow)
