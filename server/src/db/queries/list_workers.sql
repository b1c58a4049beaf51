-- Registered workers, newest first, each with the runs it leases; only Slurm job ?1's
-- when given.
SELECT w.id, w.name, w.host, w.slurm_job, w.cores, w.code_version, w.registered_at, w.last_seen_at,
       (SELECT json_group_array(r.id) FROM runs r WHERE r.worker_id = w.id AND r.status = 'leased') AS leased
FROM workers w WHERE ?1 IS NULL OR w.slurm_job = ?1 ORDER BY w.registered_at DESC, w.id
