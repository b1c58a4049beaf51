-- relnav coordinator schema, version 2: names for trained predictors. The
-- prediction endpoint resolves PredictRequest.model through this table (after
-- the built-in models, before run ids); a name can be pointed at a newer run.
CREATE TABLE model_aliases (
    name       TEXT PRIMARY KEY,
    run_id     INTEGER NOT NULL REFERENCES runs (id),
    created_at INTEGER NOT NULL,
    updated_at INTEGER NOT NULL
) WITHOUT ROWID;
CREATE INDEX model_aliases_run ON model_aliases (run_id);
