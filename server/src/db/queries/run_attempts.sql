-- Run ?1's attempts in order, each with where it ran (a forgotten worker's name
-- kept on the attempt).
SELECT a.number, a.worker_id, COALESCE(w.name, a.worker_name) AS worker_name, a.code_version, a.outcome, a.error,
       a.started_at, a.ended_at
FROM attempts a LEFT JOIN workers w ON w.id = a.worker_id WHERE a.run_id = ?1 ORDER BY a.id
