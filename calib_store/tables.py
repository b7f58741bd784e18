"""SQLModel tables of the calibration store.

The schema itself is created and upgraded by the SQL migrations in ``calib_store/migrations`` (see
:mod:`calib_store.db`); these classes map the same tables for queries.  ``tests/store`` checks that both
agree column by column.
"""

from __future__ import annotations

from sqlalchemy import Column, ForeignKeyConstraint, LargeBinary, UniqueConstraint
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
    __table_args__ = (UniqueConstraint("calibration_id", "number"),)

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
    )

    calibration_id: int = Field(primary_key=True)
    number: int = Field(primary_key=True)
    hash: str = Field(primary_key=True, foreign_key="calib_blob.hash")


STORE_TABLES = ("calib_calibration", "calib_version", "calib_version_data", "calib_change", "calib_blob",
                "calib_blob_ref")
