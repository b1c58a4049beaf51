-- Each run of sweep ?1 gets the result {value: config.value + 0.1 seed, steps: config.steps}
-- (the benchmark fixture).
INSERT INTO results (run_id, attempt_id, result, created_at)
SELECT r.id, a.id, json_object('metrics', json_object('value', json_extract(r.config, '$.value') + r.seed * 0.1,
'steps', json_extract(r.config, '$.steps'))), 1
FROM sweep_runs s JOIN runs r ON r.id = s.run_id JOIN attempts a ON a.run_id = r.id WHERE s.sweep_id = ?1
