"""Resolving a (calibration name, version) reference to an exact version, its dataset and the typed
calibration the simulator runs, with a cache.

Versions are immutable once written (an edit is a new version number), so a resolved
``(name, number, content hash)`` is cached for the life of the process together with its converted
``TcuCalibration`` (the conversion is done once per version, not per run).  Only "head" needs a
database query, and a cheap one (the head number of the calibration row).
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from sqlmodel import Session

from backend.services.errors import InvalidRequest
from calib_store.errors import NotFound
from calib_store.model import Dataset


@functools.cache
def required_parameters() -> frozenset[str]:
    """Parameters the TCU needs (every non-derived parameter of this release's ``paper-default``): an edit
    cannot remove them."""
    from backend.tcu.defaults import paper_default_dataset

    return frozenset(n for n, p in paper_default_dataset().parameters.items() if not p.derived)


def derive_hook():
    """The fuzzy compiler that derives ``FZY_OffsetMap`` (imported when first needed)."""
    from backend.tcu.fuzzy import with_compiled_offset_map

    return with_compiled_offset_map


def edit_options(limits=None) -> dict:
    """Keyword arguments of the store's write functions for API edits: derive hook, required set, limits."""
    out = {"derive": derive_hook(), "required": required_parameters()}
    if limits is not None:
        out["limits"] = limits
    return out


@dataclass
class ResolvedCalibration:
    """An exact calibration version."""

    name: str
    version: int
    content_hash: str
    dataset: Dataset
    _tcu: Any = field(default=None, repr=False)
    _tcu_pickle: bytes | None = field(default=None, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def tcu(self):
        """The simulator's typed calibration (converted once; :class:`InvalidRequest` if the dataset cannot
        drive the TCU)."""
        if self._tcu is None:
            with self._lock:
                if self._tcu is None:
                    from backend.tcu.calibration import from_dataset

                    try:
                        self._tcu = from_dataset(self.dataset)
                    except (KeyError, ValueError, TypeError) as exc:
                        raise InvalidRequest(
                            f"calibration {self.name!r} v{self.version} cannot drive the TCU: {exc}"
                        ) from exc
        return self._tcu

    def tcu_pickle(self) -> bytes:
        """The pickled typed calibration (sent to worker processes, which cache it by content hash)."""
        if self._tcu_pickle is None:
            import pickle

            self._tcu_pickle = pickle.dumps(self.tcu(), protocol=pickle.HIGHEST_PROTOCOL)
        return self._tcu_pickle


_WORKER_TCU: OrderedDict[str, Any] = OrderedDict()
_WORKER_TCU_LOCK = threading.Lock()
WORKER_TCU_ENTRIES = 32


def worker_tcu(content_hash: str, load):
    """The typed calibration of a version inside a worker process (simulation or sweep), converted once.

    The one per-process cache of calibrations on the worker side, keyed by the version's content hash
    (which names one dataset); ``load()`` makes the ``TcuCalibration`` on a miss.  LRU of
    :data:`WORKER_TCU_ENTRIES` entries.
    """
    with _WORKER_TCU_LOCK:
        hit = _WORKER_TCU.get(content_hash)
        if hit is not None:
            _WORKER_TCU.move_to_end(content_hash)
            return hit
    tcu = load()
    with _WORKER_TCU_LOCK:
        _WORKER_TCU[content_hash] = tcu
        while len(_WORKER_TCU) > WORKER_TCU_ENTRIES:
            _WORKER_TCU.popitem(last=False)
    return tcu


class CalibrationResolver:
    """Thread-safe LRU cache of resolved calibration versions (the server side; :func:`worker_tcu` is the
    worker side)."""

    def __init__(self, max_entries: int = 64) -> None:
        self._cache: OrderedDict[tuple[str, int, str], ResolvedCalibration] = OrderedDict()
        self._lock = threading.Lock()
        self._max = max_entries

    def _lookup(self, session: Session, name: str, version: int | None, field: str) -> tuple[int, str]:
        """(version number, content hash) in one small query (the store's), nothing decoded."""
        from calib_store.reads import lookup_version

        try:
            return lookup_version(session, name, version)
        except NotFound as exc:
            label = field if "has no version" not in exc.message else "version"
            raise NotFound(f"{label}: {exc.message}") from None
        finally:
            session.rollback()

    def resolve(
        self, session: Session, name: str, version: int | None, *, field: str = "calibration"
    ) -> ResolvedCalibration:
        """The exact version ``version`` (head when ``None``) of calibration ``name``.

        The cache is keyed by name, number and content hash, so a deleted and re-created version can
        never be served stale.

        Raises
        ------
        calib_store.errors.NotFound
            Naming the calibration or version when unknown.
        """
        from calib_store import repository

        number, content_hash = self._lookup(session, name, version, field)
        key = (name, number, content_hash)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
        try:
            vinfo, dataset = repository.get_version(session, name, number)
        except NotFound as exc:
            raise NotFound(f"{field}: {exc.message}") from exc
        finally:
            session.rollback()
        resolved = ResolvedCalibration(name=name, version=number, content_hash=str(vinfo.content_hash), dataset=dataset)
        with self._lock:
            self._cache[key] = resolved
            while len(self._cache) > self._max:
                self._cache.popitem(last=False)
        return resolved
