"""calib_store: versioned calibration datasets in SQLite, validation, diff, import and export.

Kept light on import: ``calib_store.model`` is pure pydantic; the database layer lives in
``calib_store.db`` / ``calib_store.repository`` (public names re-exported by ``calib_store.store``) and is
imported only by those who need it.  Nothing here imports FastAPI or ``backend``.

Modules
-------
model        the dataset (parameters, fuzzy system)
validation   plausibility checks (:func:`validate_dataset`)
diff         per-parameter, per-cell differences (:func:`diff_datasets`)
db, tables   engine (WAL, foreign keys), schema upgrades (Alembic revisions in migrations/), SQLModel tables
repository   calibrations and immutable versions: create, release, diff, history, export, import
formats      DCM 2.0, CDFX (ASAM CDF 2.0), CSV, JSON, C header
errors       NotFound, AlreadyExists, Conflict, ValidationFailed, Frozen, ImportFailed
"""
