"""The four-eyes release in the store: refused for the version's author, in the release's own transaction."""

from __future__ import annotations

import pytest

from calib_store.errors import SelfRelease
from calib_store.store import get_calibration, get_version, release_version


def test_the_author_cannot_release_and_nothing_changes(store):
    with pytest.raises(SelfRelease, match="four-eyes.*'alice'"):
        release_version(store, "cal", 1, author="alice", four_eyes=True)
    assert get_calibration(store, "cal").reference_version is None
    assert get_version(store, "cal", 1)[0].released is False
    info = release_version(store, "cal", 1, author="bob", four_eyes=True)
    assert info.released and get_calibration(store, "cal").reference_version == 1


def test_without_the_policy_the_author_may_release_and_a_released_version_stays_released(store):
    assert release_version(store, "cal", 1, author="alice").released
    # releasing again is the idempotent no-op it always was, for anyone, the author included
    assert release_version(store, "cal", 1, author="alice", four_eyes=True).released


def test_a_four_eyes_release_needs_a_name(store):
    with pytest.raises(ValueError, match="releaser"):
        release_version(store, "cal", 1, four_eyes=True)
