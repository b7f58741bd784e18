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
SLOW = {
    # spawns worker processes, each loading the kernel; kills one
    "tests/api/test_simulations.py::test_simulations_in_worker_processes_match_and_survive_a_dead_worker",
    "tests/api/test_sweeps.py::test_sweep_runs_in_worker_processes",
    "tests/sim/test_sweep.py::test_parallel_and_serial_sweeps_agree",
    "tests/sim/test_sweep.py::test_a_calibration_reaches_the_workers",
    "tests/sim/test_sweep.py::test_adaptive_never_hunts_on_the_grid_while_the_baseline_does",
    # a real server or CLI in a subprocess (imports numba, loads the kernel)
    "tests/api/test_dockerfile.py::test_serve_starts_uvicorn_and_the_healthcheck_passes",
    "tests/sim/test_cli.py::test_simulate_text_and_errors",
    "tests/sim/test_cli.py::test_simulate_json_summary",
    # Schemathesis: generated requests against every operation
    "tests/api/test_openapi_property.py::test_no_server_error",
    # fuzzy maps recompiled on finer grids, or checked against scikit-fuzzy at many points
    "tests/tcu/test_fuzzy.py::test_an_edited_system_gets_a_finer_map_that_still_meets_the_tolerance",
    "tests/tcu/test_fuzzy.py::test_edited_rule_changes_the_map",
    "tests/tcu/test_fuzzy.py::test_compiled_map_within_005_kmh_of_skfuzzy_at_random_points",
    "tests/sim/test_adaptive.py::test_an_edited_rule_changes_the_map_and_the_run",
    "tests/store/test_blobs.py::test_deleting_versions_and_calibrations_drops_only_unreferenced_blobs",
    "tests/store/test_blobs.py::test_an_edited_map_is_a_new_blob_and_both_versions_keep_their_own",
    # grids of simulations
    "tests/sim/test_adaptive.py::test_no_hunting_anywhere_on_a_dense_grid",
}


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


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """Drop the PostgreSQL test databases this process created (tests/db_backends.py)."""
    from tests.db_backends import drop_created

    drop_created()
