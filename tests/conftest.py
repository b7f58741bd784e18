"""Test tiers and time limits for the whole suite.

Tiers (see the README):

- development: ``python -m pytest -n 2 -m "not browser and not slow"`` — every module, minus the browser tests
  and the tests listed in ``SLOW`` below (or marked ``@pytest.mark.slow`` in their file);
- CI / before a merge: ``python -m pytest -n 2``, everything.

Time limits (pytest-timeout): ``timeout`` in pyproject.toml for every test (fixtures included, so a
first test that compiles the numeric kernel on a cold numba cache still fits), ``SLOW_TIMEOUT_S`` for slow
and browser tests.  A test that hangs fails with a stack dump instead of holding the run forever.
"""

from __future__ import annotations

import warnings

import pytest

SLOW_TIMEOUT_S = 900.0

#: tests that take more than a few seconds on a warm numba cache (measured with ``--durations``); kept here,
#: not in their files, so that the tiers can be tuned in one place.  ``file::name`` (all parametrisations).
SLOW: set[str] = set()


def _slow_key(item: pytest.Item) -> str:
    return f"{item.nodeid.split('::', 1)[0]}::{getattr(item, 'originalname', item.name)}"


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the ``SLOW`` tests before ``-m`` deselects (tryfirst: before the mark plugin's hook)."""
    seen_files, seen = set(), set()
    for item in items:
        key = _slow_key(item)
        seen_files.add(key.split("::", 1)[0])
        if key in SLOW:
            item.add_marker(pytest.mark.slow)
            seen.add(key)
    stale = sorted(k for k in SLOW - seen if k.split("::", 1)[0] in seen_files)
    if stale:
        warnings.warn(f"tests/conftest.py SLOW names tests that no longer exist: {stale}", stacklevel=1)


def pytest_collection_finish(session: pytest.Session) -> None:
    """Slow and browser tests get the long limit (after every collection hook, so that the browser marker
    that tests/browser/conftest.py adds in its own hook is seen); an explicit ``timeout`` mark wins."""
    for item in session.items:
        if item.get_closest_marker("timeout") is None and (
            item.get_closest_marker("slow") is not None or item.get_closest_marker("browser") is not None
        ):
            item.add_marker(pytest.mark.timeout(SLOW_TIMEOUT_S))
