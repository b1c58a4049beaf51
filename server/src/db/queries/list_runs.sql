-- A page of runs by id after ?1, each filter applied when given: sweep ?2, status ?3,
-- kind ?4; ?5 rows at most.
SELECT r.id, r.kind, r.seed, r.status, r.attempts, r.max_attempts, r.priority, r.progress, r.phase, r.last_error, r.worker_id, r.code_version, r.created_at, r.finished_at
FROM runs r
WHERE r.id > ?1
  AND (?2 IS NULL OR r.id IN (SELECT run_id FROM sweep_runs WHERE sweep_id = ?2))
  AND (?3 IS NULL OR r.status = ?3)
  AND (?4 IS NULL OR r.kind = ?4)
ORDER BY r.id LIMIT ?5
