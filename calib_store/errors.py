"""Exceptions of the calibration store (no FastAPI here: the API maps them to HTTP statuses).

=================  ======  ==========================================================
exception          HTTP    meaning
=================  ======  ==========================================================
NotFound           404     unknown calibration, version or parameter
AlreadyExists      409     a calibration (or an account) of that name exists
InvalidAccount     422     a user name, role or token setting that cannot be stored
Conflict           409     the base version is not the head; carries the diff base→head
ValidationFailed   422     plausibility problems; carries the full list
NoChange           422     the edit or file changes nothing (a ValidationFailed)
Frozen             409     a released version cannot be changed or deleted
SelfRelease        403     four-eyes release: the releaser wrote the version to be released
ImportFailed       422     a file could not be parsed
TooLarge           413     a dataset or file beyond the configured size limits
Busy               503     the database stayed locked by other writers (retry)
=================  ======  ==========================================================

The HTTP statuses are applied by the application (``backend.app.errors``), in one table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from calib_store.diff import Diff
    from calib_store.validation import Problem


class StoreError(Exception):
    """Base class of all calibration-store errors; ``message`` is readable by engineers."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def detail(self) -> Any:
        """JSON-ready body (``detail`` of the HTTP error)."""
        return self.message


class NotFound(StoreError):
    """Unknown calibration, version or parameter."""


class AlreadyExists(StoreError):
    """A calibration of that name already exists."""


class InvalidAccount(StoreError):
    """A user name, role or token setting that cannot be stored (``calib_store.accounts``)."""


class Frozen(StoreError):
    """The version is released (frozen reference): it cannot be changed or deleted."""


class Conflict(StoreError):
    """The write was based on a version that is no longer the head; nothing was written.

    Attributes
    ----------
    head_version : int
        The current head.
    diff : Diff
        What changed between the writer's base version and the head.
    """

    def __init__(self, message: str, *, head_version: int, diff: Diff) -> None:
        super().__init__(message)
        self.head_version = head_version
        self.diff = diff

    def detail(self) -> dict[str, Any]:
        return {
            "message": self.message,
            "head_version": self.head_version,
            "diff": self.diff.model_dump(mode="json"),
        }


class ValidationFailed(StoreError):
    """Plausibility checks failed; ``problems`` lists every problem found (nothing was written)."""

    def __init__(self, message: str, problems: list[Problem]) -> None:
        super().__init__(message)
        self.problems = list(problems)

    def detail(self) -> dict[str, Any]:
        return {"message": self.message, "problems": [p.model_dump(mode="json") for p in self.problems]}


class ImportFailed(StoreError):
    """A calibration file could not be parsed (bad syntax, unknown format)."""

    def __init__(self, message: str, problems: list[Problem] | None = None) -> None:
        super().__init__(message)
        self.problems = list(problems or [])

    def detail(self) -> dict[str, Any]:
        return {"message": self.message, "problems": [p.model_dump(mode="json") for p in self.problems]}


class TooLarge(StoreError):
    """The dataset or file exceeds a configured limit (parameters, cells); nothing was written."""


class SelfRelease(StoreError):
    """Four-eyes release: the releaser is the author of the version to be released; nothing was changed."""


class Busy(StoreError):
    """The database stayed locked by other writers for every retry; nothing was written."""


class NoChange(ValidationFailed):
    """The edit or imported file changes nothing: no version was written (``report`` of an import, if any)."""

    def __init__(self, message: str, problems: list[Problem], report: Any = None) -> None:
        super().__init__(message, problems)
        self.report = report

    def detail(self) -> dict[str, Any]:
        out = super().detail()
        if self.report is not None:
            out["report"] = self.report.model_dump(mode="json")
        return out
