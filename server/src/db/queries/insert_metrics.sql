-- Metric points: the statement's head; one `(?, ?, ?, ?, ?)` row of (run_id, attempt,
-- step, name, value) per point is appended, a batch a statement.
INSERT INTO metrics (run_id, attempt, step, name, value) VALUES
