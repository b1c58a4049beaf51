-- An attempt from a bundle; its lease token is fresh (never a lease here).
INSERT INTO attempts (run_id, number, worker_id, worker_name, lease_token, code_version, started_at, ended_at,
                      outcome, error)
VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)
RETURNING id
