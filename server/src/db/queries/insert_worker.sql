INSERT INTO workers (id, host, cores, code_version, kinds, registered_at, last_seen_at, name, slurm_job)
VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?6, ?7, ?8)
