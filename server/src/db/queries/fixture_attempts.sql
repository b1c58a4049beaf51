-- One succeeded attempt of worker ?2 for every run of sweep ?1 (the benchmark fixture).
INSERT INTO attempts (run_id, number, worker_id, lease_token, code_version, started_at, ended_at, outcome)
SELECT run_id, 1, ?2, ?2 || '-' || run_id, ?2, 0, 1, 'succeeded' FROM sweep_runs WHERE sweep_id = ?1
