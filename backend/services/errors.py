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


class BadRequest(ServiceError):
    """The request cannot be understood in its context (an unknown sign-in state...) (400)."""


class Unauthenticated(ServiceError):
    """No valid credentials: sign in or send a token (401, with ``WWW-Authenticate``)."""


class Forbidden(ServiceError):
    """Signed in, but not allowed: role, policy or CSRF check (403)."""


class Conflicting(ServiceError):
    """The request conflicts with what exists (an account name taken...) (409)."""


class UnsupportedType(ServiceError):
    """An upload of a type that cannot be imported (415)."""


class TooManyRequests(ServiceError):
    """A rate limit: retry after ``retry_after_s`` seconds (429, with ``Retry-After``)."""

    def __init__(self, message: str, retry_after_s: int = 1) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s


class UpstreamFailed(ServiceError):
    """Another server (the identity provider) did not answer as it should (502)."""
