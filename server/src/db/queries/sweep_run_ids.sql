SELECT run_id FROM sweep_runs WHERE sweep_id = ?1 ORDER BY run_id
