"""Who released a version and when (read-only; the release itself is ``repository.release_version``)."""

from __future__ import annotations

from datetime import UTC, datetime

from pydantic import BaseModel
from sqlmodel import Session, select

from calib_store.errors import NotFound
from calib_store.tables import CalibrationRow, VersionRow


class ReleaseRecord(BaseModel):
    """Release state of one version.

    Attributes
    ----------
    calibration : str
    version : int
    released : bool
    released_at : datetime or None
        UTC time of the release.
    released_by : str or None
        Who released it (as recorded by the release request).
    reference_version : int or None
        The calibration's reference (latest released) version.
    """

    calibration: str
    version: int
    released: bool
    released_at: datetime | None = None
    released_by: str | None = None
    reference_version: int | None = None


def _dt(s: str | None) -> datetime | None:
    if not s:
        return None
    d = datetime.fromisoformat(s)
    return d if d.tzinfo else d.replace(tzinfo=UTC)


def release_record(session: Session, name: str, n: int) -> ReleaseRecord:
    """Release state of version ``n`` of ``name``.

    Raises
    ------
    NotFound
        Unknown calibration or version.
    """
    cal = session.exec(select(CalibrationRow).where(CalibrationRow.name == name)).first()
    if cal is None:
        raise NotFound(f"unknown calibration {name!r}")
    row = session.exec(select(VersionRow).where(VersionRow.calibration_id == cal.id, VersionRow.number == n)).first()
    if row is None:
        raise NotFound(f"calibration {name!r} has no version {n}")
    return ReleaseRecord(
        calibration=name,
        version=n,
        released=row.released_at is not None,
        released_at=_dt(row.released_at),
        released_by=row.released_by,
        reference_version=cal.reference_version,
    )
