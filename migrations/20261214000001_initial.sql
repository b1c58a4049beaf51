-- relnav coordinator schema, version 1. Times are integer milliseconds since the
-- Unix epoch. Never edit this file once applied: add a new migration instead.

CREATE TABLE workers (
    id           TEXT PRIMARY KEY,
    host         TEXT NOT NULL,
    cores        INTEGER NOT NULL,
    code_version TEXT NOT NULL,
    kinds        TEXT NOT NULL,          -- JSON array of job kind names
    registered_at INTEGER NOT NULL,
    last_seen_at INTEGER NOT NULL
);

CREATE TABLE sweeps (
    id           INTEGER PRIMARY KEY,
    name         TEXT NOT NULL,
    kind         TEXT NOT NULL,
    spec         TEXT NOT NULL,          -- the submitted spec, as JSON
    created_at   INTEGER NOT NULL,
    cancelled_at INTEGER
);

CREATE TABLE runs (
    id               INTEGER PRIMARY KEY,
    kind             TEXT NOT NULL,
    config           TEXT NOT NULL,      -- canonical JSON: defaults filled, keys sorted
    config_hash      TEXT NOT NULL,      -- sha256 of kind, newline, canonical config
    seed             INTEGER NOT NULL,
    code_version     TEXT NOT NULL,      -- git commit of the coordinator that queued it
    priority         INTEGER NOT NULL DEFAULT 0,
    status           TEXT NOT NULL DEFAULT 'queued'
        CHECK (status IN ('queued', 'leased', 'succeeded', 'failed', 'dead', 'cancelled')),
    attempts         INTEGER NOT NULL DEFAULT 0,
    max_attempts     INTEGER NOT NULL CHECK (max_attempts >= 1),
    requires_cpus    INTEGER NOT NULL DEFAULT 1,
    lease_token      TEXT,
    lease_expires_at INTEGER,
    not_before       INTEGER NOT NULL DEFAULT 0,
    worker_id        TEXT,
    progress         REAL NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    last_error       TEXT,
    created_at       INTEGER NOT NULL,
    updated_at       INTEGER NOT NULL,
    finished_at      INTEGER,
    CHECK ((status = 'leased') = (lease_token IS NOT NULL))
);
CREATE INDEX runs_ready ON runs (status, priority DESC, id);
CREATE INDEX runs_dedup ON runs (kind, config_hash, seed);
CREATE INDEX runs_lease ON runs (status, lease_expires_at);

CREATE TABLE run_deps (
    run_id     INTEGER NOT NULL REFERENCES runs (id),
    depends_on INTEGER NOT NULL REFERENCES runs (id),
    PRIMARY KEY (run_id, depends_on)
) WITHOUT ROWID;
CREATE INDEX run_deps_reverse ON run_deps (depends_on);

CREATE TABLE sweep_runs (
    sweep_id INTEGER NOT NULL REFERENCES sweeps (id),
    run_id   INTEGER NOT NULL REFERENCES runs (id),
    point    TEXT NOT NULL,              -- JSON object: grid path -> value, plus the seed
    reused   INTEGER NOT NULL,           -- 1 when the run existed before this sweep
    PRIMARY KEY (sweep_id, run_id)
) WITHOUT ROWID;
CREATE INDEX sweep_runs_run ON sweep_runs (run_id);

CREATE TABLE attempts (
    id           INTEGER PRIMARY KEY,
    run_id       INTEGER NOT NULL REFERENCES runs (id),
    number       INTEGER NOT NULL,
    worker_id    TEXT NOT NULL,
    lease_token  TEXT NOT NULL UNIQUE,
    code_version TEXT NOT NULL,          -- git commit of the worker that ran it
    started_at   INTEGER NOT NULL,
    ended_at     INTEGER,
    outcome      TEXT NOT NULL DEFAULT 'running'
        CHECK (outcome IN ('running', 'succeeded', 'failed', 'lost', 'cancelled', 'released')),
    error        TEXT
);
CREATE INDEX attempts_run ON attempts (run_id);

CREATE TABLE metrics (
    run_id  INTEGER NOT NULL REFERENCES runs (id),
    attempt INTEGER NOT NULL,
    step    INTEGER NOT NULL,
    name    TEXT NOT NULL,
    value   REAL NOT NULL
);
CREATE INDEX metrics_run_name ON metrics (run_id, name, step);

CREATE TABLE results (
    run_id     INTEGER PRIMARY KEY REFERENCES runs (id),
    attempt_id INTEGER NOT NULL REFERENCES attempts (id),
    result     TEXT NOT NULL,            -- JSON: { "metrics": {..}, "details": .. }
    created_at INTEGER NOT NULL
);

CREATE TABLE blobs (
    sha256 TEXT PRIMARY KEY,
    size   INTEGER NOT NULL,
    data   BLOB NOT NULL
) WITHOUT ROWID;

CREATE TABLE artifacts (
    run_id     INTEGER NOT NULL REFERENCES runs (id),
    name       TEXT NOT NULL,
    sha256     TEXT NOT NULL REFERENCES blobs (sha256),
    size       INTEGER NOT NULL,
    attempt    INTEGER NOT NULL,
    created_at INTEGER NOT NULL,
    PRIMARY KEY (run_id, name)
) WITHOUT ROWID;
