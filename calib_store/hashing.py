"""Content hash of a dataset, computed incrementally, and a small cache of decoded versions.

:func:`content_hash` gives exactly :meth:`calib_store.model.Dataset.content_hash` (SHA-256 of the canonical
JSON), but builds the canonical JSON from per-parameter fragments, so that a fragment known for an unchanged
parameter object (the same object as in the base version) is reused instead of re-serialised.  With a
99×99 offset map a full hash costs several ms; a one-cell edit re-serialises only the edited parameter.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

from calib_store.model import Dataset, Parameter, canonical_dump, dataset_extras


def _dumps(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


@dataclass
class Fragments:
    """Canonical JSON fragments of the parameters of one dataset (keyed by name, valid for that object)."""

    by_name: dict[str, tuple[Parameter, str]] = field(default_factory=dict)


def content_hash(ds: Dataset, known: Fragments | None = None) -> tuple[str, Fragments]:
    """``ds.content_hash()`` and the fragments used (reusing those of ``known`` for identical objects)."""
    out = Fragments()
    parts = []
    for name in sorted(ds.parameters):
        p = ds.parameters[name]
        hit = known.by_name.get(name) if known is not None else None
        frag = hit[1] if hit is not None and hit[0] is p else _dumps(canonical_dump(p))
        out.by_name[name] = (p, frag)
        parts.append(f"{_dumps(name)}:{frag}")
    fuzzy = _dumps(ds.fuzzy.model_dump()) if ds.fuzzy is not None else "null"
    extras = dataset_extras(ds)  # in the key order of the canonical JSON (sort_keys)
    pre = f'"functions":{_dumps(extras["functions"])},' if "functions" in extras else ""
    mid = "".join(f",{_dumps(k)}:{_dumps(extras[k])}" for k in ("header", "origin") if k in extras)
    blob = "{" + pre + '"fuzzy":' + fuzzy + mid + ',"parameters":{' + ",".join(parts) + "}}"
    return hashlib.sha256(blob.encode()).hexdigest(), out


class DatasetCache:
    """LRU of decoded datasets by content hash (versions are immutable, so a hash names one dataset).

    The cached objects are shared: only read-only users (the store's own diff and write paths) get them.
    """

    def __init__(self, size: int = 16) -> None:
        self._items: OrderedDict[str, tuple[Dataset, Fragments | None]] = OrderedDict()
        self._lock = threading.Lock()
        self._size = size

    def get(self, digest: str) -> tuple[Dataset, Fragments | None] | None:
        with self._lock:
            hit = self._items.get(digest)
            if hit is not None:
                self._items.move_to_end(digest)
            return hit

    def put(self, digest: str, ds: Dataset, fragments: Fragments | None = None) -> None:
        with self._lock:
            self._items[digest] = (ds, fragments)
            self._items.move_to_end(digest)
            while len(self._items) > self._size:
                self._items.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


CACHE = DatasetCache()
