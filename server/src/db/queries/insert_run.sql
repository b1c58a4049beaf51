INSERT INTO runs (kind, config, config_hash, seed, code_version, priority, max_attempts, requires_cpus,
                  created_at, updated_at)
VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?9)
RETURNING id
