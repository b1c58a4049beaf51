-- Leases the highest-priority ready run that fits the worker: queued, past its
-- backoff, not being cancelled, needing no more threads than offered, of a kind
-- the worker runs, with every dependency succeeded, and, when the worker drains
-- given sweeps (?6, a JSON array of ids, or NULL for any run), a run of those
-- sweeps or one they depend on, however indirectly. SQLite serialises writers,
-- so no two claimers can take the same run.
UPDATE runs
SET status = 'leased', lease_token = ?1, lease_expires_at = ?2, worker_id = ?3,
    attempts = attempts + 1, progress = 0, phase = NULL, updated_at = ?4
WHERE id = (
    SELECT r.id FROM runs r
    WHERE r.status = 'queued' AND r.not_before <= ?4 AND r.cancel_requested = 0
      AND r.requires_cpus <= ?5
      AND r.kind IN (SELECT value FROM json_each((SELECT kinds FROM workers WHERE id = ?3)))
      AND NOT EXISTS (
          SELECT 1 FROM run_deps d JOIN runs p ON p.id = d.depends_on
          WHERE d.run_id = r.id AND p.status <> 'succeeded')
      AND (?6 IS NULL OR EXISTS (
          -- r and the runs that depend on it, however indirectly (run_deps_reverse),
          -- are few; one of them in a wanted sweep (sweep_runs_run) makes r wanted.
          WITH RECURSIVE dependents(id) AS (
              SELECT r.id
              UNION
              SELECT d.run_id FROM run_deps d JOIN dependents u ON d.depends_on = u.id)
          SELECT 1 FROM dependents u JOIN sweep_runs sr ON sr.run_id = u.id
          WHERE sr.sweep_id IN (SELECT value FROM json_each(?6))))
    ORDER BY r.priority DESC, r.id
    LIMIT 1)
RETURNING id, kind, config, seed, attempts
