-- A run's metric points in the order they were reported, for the incremental
-- GET /v1/runs/{id}/series: an index on run_id alone is ordered by (run_id, rowid),
-- so `run_id = ? AND rowid > ?` is a range seek that reads the points in rowid order
-- with no sort. Metric points are never deleted and writers are serialised, so a
-- rowid a reader has seen is never followed by a smaller one committed later.
CREATE INDEX metrics_run_rowid ON metrics (run_id);
