-- calib_store schema 3: accounts, API tokens and browser sessions, OpenID Connect login states, and the
-- append-only, hash-chained audit log.  Secrets are never stored: passwords as argon2id hashes, tokens and
-- sessions as the SHA-256 of the random token.
CREATE TABLE auth_user (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    display_name TEXT NOT NULL DEFAULT '',
    role TEXT NOT NULL CHECK (role IN ('viewer', 'engineer', 'releaser', 'admin')),
    password_hash TEXT,                 -- argon2id; NULL for accounts that sign in only through OpenID Connect
    oidc_subject TEXT UNIQUE,           -- "issuer|sub" of an OpenID Connect account
    disabled INTEGER NOT NULL DEFAULT 0,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);

CREATE TABLE auth_token (
    id INTEGER PRIMARY KEY,
    user_id INTEGER NOT NULL REFERENCES auth_user(id) ON DELETE CASCADE,
    kind TEXT NOT NULL CHECK (kind IN ('api', 'session')),
    token_hash TEXT NOT NULL UNIQUE,    -- SHA-256 (hex) of the token
    prefix TEXT NOT NULL,               -- first characters, to recognise a token in a list
    label TEXT NOT NULL DEFAULT '',
    scope TEXT NOT NULL CHECK (scope IN ('viewer', 'engineer', 'releaser', 'admin')),
    csrf_token TEXT,                    -- sessions only: the value the X-CSRF-Token header must carry
    created_at TEXT NOT NULL,
    expires_at TEXT NOT NULL,
    last_used_at TEXT,
    revoked_at TEXT
);
CREATE INDEX ix_auth_token_user ON auth_token (user_id, kind);

CREATE TABLE auth_oidc_state (
    state TEXT PRIMARY KEY,
    nonce TEXT NOT NULL,
    code_verifier TEXT NOT NULL,
    created_at TEXT NOT NULL
);

-- Each entry's hash is SHA-256 over the previous entry's hash and this entry's fields (see calib_store.audit).
CREATE TABLE audit_log (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    actor TEXT NOT NULL,
    role TEXT NOT NULL DEFAULT '',
    action TEXT NOT NULL,
    target TEXT NOT NULL DEFAULT '',
    outcome TEXT NOT NULL,
    client TEXT NOT NULL DEFAULT '',
    content_hash TEXT NOT NULL DEFAULT '',
    details TEXT NOT NULL DEFAULT '{}',
    prev_hash TEXT NOT NULL,
    entry_hash TEXT NOT NULL UNIQUE
);

CREATE TRIGGER audit_log_no_update
BEFORE UPDATE ON audit_log
BEGIN
    SELECT RAISE(ABORT, 'the audit log is append-only');
END;

CREATE TRIGGER audit_log_no_delete
BEFORE DELETE ON audit_log
BEGIN
    SELECT RAISE(ABORT, 'the audit log is append-only');
END;

-- An administrator's deletion of a calibration that has released versions (with a reason, audited) is the
-- only way a released version leaves the store: the deletion holds a permit row for the calibration for the
-- length of its transaction, and the frozen-delete triggers let it through.
CREATE TABLE auth_deletion_permit (
    calibration_id INTEGER PRIMARY KEY,
    reason TEXT NOT NULL,
    actor TEXT NOT NULL
);

DROP TRIGGER calib_version_frozen_delete;
CREATE TRIGGER calib_version_frozen_delete
BEFORE DELETE ON calib_version
WHEN OLD.released_at IS NOT NULL
     AND NOT EXISTS (SELECT 1 FROM auth_deletion_permit p WHERE p.calibration_id = OLD.calibration_id)
BEGIN
    SELECT RAISE(ABORT, 'a released calibration version is frozen');
END;

DROP TRIGGER calib_version_data_frozen_delete;
CREATE TRIGGER calib_version_data_frozen_delete
BEFORE DELETE ON calib_version_data
WHEN (SELECT released_at FROM calib_version v
      WHERE v.calibration_id = OLD.calibration_id AND v.number = OLD.number) IS NOT NULL
     AND NOT EXISTS (SELECT 1 FROM auth_deletion_permit p WHERE p.calibration_id = OLD.calibration_id)
BEGIN
    SELECT RAISE(ABORT, 'a released calibration version is frozen');
END;
