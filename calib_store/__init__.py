"""calib_store: versioned calibration datasets in SQLite, validation, diff, import and export.

Kept light on import: ``calib_store.model`` is pure pydantic; the database layer lives in
``calib_store.db`` / ``calib_store.repository`` and is imported only by those who need it.
"""
