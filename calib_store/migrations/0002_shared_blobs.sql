-- calib_store schema 2: large parameters (maps of a few kB and more, e.g. the 99 × 99 compiled offset map)
-- are stored once by content and referenced from the versions that hold them, instead of once per version.
CREATE TABLE calib_blob (
    hash TEXT PRIMARY KEY,          -- SHA-256 of the parameter's JSON
    data BLOB NOT NULL              -- zlib-compressed JSON of the parameter
);

CREATE TABLE calib_blob_ref (
    calibration_id INTEGER NOT NULL,
    number INTEGER NOT NULL,
    hash TEXT NOT NULL REFERENCES calib_blob(hash),
    PRIMARY KEY (calibration_id, number, hash),
    FOREIGN KEY (calibration_id, number) REFERENCES calib_version(calibration_id, number) ON DELETE CASCADE
);
CREATE INDEX ix_calib_blob_ref_hash ON calib_blob_ref (hash);

-- Content-addressed rows never change; a blob still referenced cannot be deleted (foreign key).
CREATE TRIGGER calib_blob_immutable
BEFORE UPDATE ON calib_blob
BEGIN
    SELECT RAISE(ABORT, 'stored parameter blobs are immutable');
END;

CREATE TRIGGER calib_blob_ref_immutable
BEFORE UPDATE ON calib_blob_ref
BEGIN
    SELECT RAISE(ABORT, 'calibration versions are immutable');
END;
