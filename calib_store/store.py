"""Public API of the calibration store (one import for the backend and the tests).

>>> from calib_store.store import make_engine, init_db, create_calibration, create_version  # doctest: +SKIP
"""

from calib_store.db import init_db, make_engine, migrate, schema_version
from calib_store.diff import Diff, diff_datasets
from calib_store.errors import (
    AlreadyExists,
    Conflict,
    Frozen,
    ImportFailed,
    NotFound,
    StoreError,
    ValidationFailed,
)
from calib_store.formats.common import ImportReport, SkippedItem
from calib_store.formats.registry import EXPORT_FORMATS, IMPORT_FORMATS
from calib_store.info import CalibrationInfo, HistoryEntry, VersionInfo
from calib_store.repository import (
    apply_changes,
    clear_caches,
    compare_with_reference,
    create_calibration,
    create_version,
    delete_calibration,
    delete_version,
    diff_versions,
    export_version,
    get_calibration,
    get_dataset,
    get_version,
    import_file,
    list_calibrations,
    list_versions,
    parameter_history,
    plan_import,
    preview_import,
    release_version,
    rollback_version,
    seed_if_empty,
)
from calib_store.validation import Problem, validate_dataset

__all__ = [
    "AlreadyExists",
    "CalibrationInfo",
    "Conflict",
    "Diff",
    "EXPORT_FORMATS",
    "Frozen",
    "HistoryEntry",
    "IMPORT_FORMATS",
    "ImportFailed",
    "ImportReport",
    "NotFound",
    "Problem",
    "SkippedItem",
    "StoreError",
    "ValidationFailed",
    "VersionInfo",
    "apply_changes",
    "clear_caches",
    "compare_with_reference",
    "create_calibration",
    "create_version",
    "delete_calibration",
    "delete_version",
    "diff_datasets",
    "diff_versions",
    "export_version",
    "get_calibration",
    "get_dataset",
    "get_version",
    "import_file",
    "init_db",
    "list_calibrations",
    "list_versions",
    "make_engine",
    "migrate",
    "parameter_history",
    "plan_import",
    "preview_import",
    "release_version",
    "rollback_version",
    "schema_version",
    "seed_if_empty",
    "validate_dataset",
]
