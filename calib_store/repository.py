"""The calibration store: named calibrations holding immutable versions 1..N of a dataset.

One import for the whole store API; the work is done, one concern per module, in

==================  ========================================================================================
module              concern
==================  ========================================================================================
``rows``            row queries, write transactions, retry on contention, row → read model
``encoding``        stored form of a dataset (compressed JSON) and the large parameters kept once (blobs)
``version_cache``   decoded datasets by content hash, and the incremental version listing
``reads``           calibrations, versions, diffs, parameter history, version lookup
``edits``           new calibrations and versions (compute first, write last), definitions, release, delete
``transfer``        export to a file and import of a file
==================  ========================================================================================

An index table ``calib_change`` lists the parameters each version added, changed or removed against its
parent, so the history of a parameter needs no old datasets. Reading one version is one indexed row, one
query for its blobs and one ``model_validate_json``. The calibration row keeps head, reference and counts,
so listing needs no aggregate over the versions.  See :mod:`calib_store.edits` for the concurrency rules.
"""

from __future__ import annotations

from calib_store.edits import (
    CALIBRATION_NAME_RE,
    DEFAULT_LIMITS,
    DEFINITION_FIELDS,
    FUZZY_KEY,
    VALUE_FIELDS,
    Derive,
    Limits,
    apply_changes,
    change_definition,
    check_required,
    check_size,
    create_calibration,
    create_version,
    delete_calibration,
    delete_version,
    prepare_dataset,
    release_version,
    rollback_version,
    seed_if_empty,
)
from calib_store.encoding import BLOB_MIN_BYTES, decode_dataset, encode_dataset
from calib_store.reads import (
    compare_with_reference,
    diff_versions,
    get_calibration,
    get_dataset,
    get_version,
    list_calibrations,
    list_versions,
    lookup_version,
    parameter_history,
)
from calib_store.transfer import export_version, import_file
from calib_store.version_cache import clear_caches

__all__ = [
    "BLOB_MIN_BYTES",
    "CALIBRATION_NAME_RE",
    "DEFAULT_LIMITS",
    "DEFINITION_FIELDS",
    "FUZZY_KEY",
    "VALUE_FIELDS",
    "Derive",
    "Limits",
    "apply_changes",
    "change_definition",
    "check_required",
    "check_size",
    "clear_caches",
    "compare_with_reference",
    "create_calibration",
    "create_version",
    "decode_dataset",
    "delete_calibration",
    "delete_version",
    "diff_versions",
    "encode_dataset",
    "export_version",
    "get_calibration",
    "get_dataset",
    "get_version",
    "import_file",
    "list_calibrations",
    "list_versions",
    "lookup_version",
    "parameter_history",
    "prepare_dataset",
    "release_version",
    "rollback_version",
    "seed_if_empty",
]
