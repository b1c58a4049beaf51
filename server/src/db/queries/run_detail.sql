-- Run ?1 with its config and result.
SELECT r.id, r.kind, r.seed, r.status, r.attempts, r.max_attempts, r.priority, r.progress, r.phase, r.last_error, r.worker_id, r.code_version, r.created_at, r.finished_at, r.config, r.config_hash, res.result
FROM runs r LEFT JOIN results res ON res.run_id = r.id WHERE r.id = ?1
