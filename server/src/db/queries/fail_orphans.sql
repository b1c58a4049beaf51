-- Queued runs that can never start because a dependency ended without success.
UPDATE runs
SET status = 'failed', updated_at = ?1, finished_at = ?1,
    last_error = (SELECT 'dependency run ' || p.id || ' is ' || p.status
                  FROM run_deps d JOIN runs p ON p.id = d.depends_on
                  WHERE d.run_id = runs.id AND p.status IN ('failed', 'dead', 'cancelled')
                  ORDER BY p.id LIMIT 1)
WHERE status = 'queued' AND EXISTS (
    SELECT 1 FROM run_deps d JOIN runs p ON p.id = d.depends_on
    WHERE d.run_id = runs.id AND p.status IN ('failed', 'dead', 'cancelled'))
