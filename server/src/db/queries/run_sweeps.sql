-- The sweeps run ?1 belongs to.
SELECT sweep_id FROM sweep_runs WHERE run_id = ?1 ORDER BY sweep_id
