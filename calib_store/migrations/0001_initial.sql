-- calib_store schema 1: calibrations, immutable versions, per-version change index.
CREATE TABLE calib_calibration (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    description TEXT NOT NULL DEFAULT '',
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    head_version INTEGER NOT NULL DEFAULT 0,
    reference_version INTEGER,
    version_count INTEGER NOT NULL DEFAULT 0,
    last_author TEXT NOT NULL DEFAULT '',
    last_message TEXT NOT NULL DEFAULT ''
);

CREATE TABLE calib_version (
    id INTEGER PRIMARY KEY,
    calibration_id INTEGER NOT NULL REFERENCES calib_calibration(id) ON DELETE CASCADE,
    number INTEGER NOT NULL CHECK (number >= 1),
    parent INTEGER,
    author TEXT NOT NULL,
    message TEXT NOT NULL DEFAULT '',
    created_at TEXT NOT NULL,
    content_hash TEXT NOT NULL,
    released_at TEXT,
    released_by TEXT,
    UNIQUE (calibration_id, number)
);

-- The dataset of a version (zlib-compressed JSON) lives apart so that listing versions scans small rows.
CREATE TABLE calib_version_data (
    calibration_id INTEGER NOT NULL,
    number INTEGER NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (calibration_id, number),
    FOREIGN KEY (calibration_id, number) REFERENCES calib_version(calibration_id, number) ON DELETE CASCADE
);

CREATE TABLE calib_change (
    calibration_id INTEGER NOT NULL,
    number INTEGER NOT NULL,
    parameter TEXT NOT NULL,
    change TEXT NOT NULL CHECK (change IN ('added', 'changed', 'removed')),
    PRIMARY KEY (calibration_id, parameter, number),
    FOREIGN KEY (calibration_id, number) REFERENCES calib_version(calibration_id, number) ON DELETE CASCADE
);
CREATE INDEX ix_calib_change_version ON calib_change (calibration_id, number);
-- released versions of a calibration (few rows), for the listing cache
CREATE INDEX ix_calib_version_released ON calib_version (calibration_id, number) WHERE released_at IS NOT NULL;

-- Versions are immutable: only the release stamp may be set, once.
CREATE TRIGGER calib_version_immutable
BEFORE UPDATE OF calibration_id, number, parent, author, message, created_at, content_hash ON calib_version
BEGIN
    SELECT RAISE(ABORT, 'calibration versions are immutable');
END;

CREATE TRIGGER calib_version_data_immutable
BEFORE UPDATE ON calib_version_data
BEGIN
    SELECT RAISE(ABORT, 'calibration versions are immutable');
END;

CREATE TRIGGER calib_version_data_frozen_delete
BEFORE DELETE ON calib_version_data
WHEN (SELECT released_at FROM calib_version v
      WHERE v.calibration_id = OLD.calibration_id AND v.number = OLD.number) IS NOT NULL
BEGIN
    SELECT RAISE(ABORT, 'a released calibration version is frozen');
END;

CREATE TRIGGER calib_change_immutable
BEFORE UPDATE ON calib_change
BEGIN
    SELECT RAISE(ABORT, 'calibration versions are immutable');
END;

CREATE TRIGGER calib_version_release_once
BEFORE UPDATE OF released_at, released_by ON calib_version
WHEN OLD.released_at IS NOT NULL
BEGIN
    SELECT RAISE(ABORT, 'a released calibration version is frozen');
END;

CREATE TRIGGER calib_version_frozen_delete
BEFORE DELETE ON calib_version
WHEN OLD.released_at IS NOT NULL
BEGIN
    SELECT RAISE(ABORT, 'a released calibration version is frozen');
END;
