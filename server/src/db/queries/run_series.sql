-- A run's metric points reported after the rowid ?2, optionally of the name ?3, in
-- the order they were reported, at most ?4 of them: a range seek on
-- metrics_run_rowid (run_id, then rowid), so a poll reads only the new points.
-- Both `/v1/runs/{id}/series` and `/v1/runs/{id}/metrics` page on it.
SELECT rowid AS id, attempt, name, step, value FROM metrics
WHERE run_id = ?1 AND rowid > ?2 AND (?3 IS NULL OR name = ?3)
ORDER BY rowid
LIMIT ?4
