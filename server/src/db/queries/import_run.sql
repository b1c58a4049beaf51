-- A run from a bundle, stored with the state it was exported in (a leased one as queued).
INSERT INTO runs (kind, config, config_hash, seed, code_version, priority, status, attempts, max_attempts,
                  requires_cpus, progress, last_error, created_at, updated_at, finished_at)
VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)
RETURNING id
