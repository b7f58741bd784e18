"""Domain errors of the services (no HTTP here: ``backend.app.errors`` maps them to statuses, in one table).

The store's own errors (:mod:`calib_store.errors`) are raised through unchanged.
"""

from __future__ import annotations


class ServiceError(Exception):
    """Base class; ``message`` is readable by engineers and names the field at fault."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def detail(self):
        return self.message


class UnknownResource(ServiceError):
    """A scenario, run or other referenced thing does not exist (404)."""


class InvalidRequest(ServiceError):
    """The request is well-formed but cannot be carried out as asked (422)."""


class Unavailable(ServiceError):
    """The service is busy or a worker died; retry after ``retry_after_s`` seconds (503)."""

    def __init__(self, message: str, retry_after_s: int = 1) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s
