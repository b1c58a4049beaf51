-- Points an alias at a run, keeping its creation time when it already existed.
-- The caller has checked, in the same transaction, that the run is a succeeded
-- predict.train run with a checkpoint.
INSERT INTO model_aliases (name, run_id, created_at, updated_at) VALUES (?1, ?2, ?3, ?3)
ON CONFLICT (name) DO UPDATE SET run_id = excluded.run_id, updated_at = excluded.updated_at
RETURNING name, run_id, created_at, updated_at
