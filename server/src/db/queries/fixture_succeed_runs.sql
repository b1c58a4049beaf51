-- Every run of sweep ?1 marked succeeded (the benchmark fixture).
UPDATE runs SET status = 'succeeded', attempts = 1, progress = 1.0, finished_at = 1
WHERE id IN (SELECT run_id FROM sweep_runs WHERE sweep_id = ?1)
