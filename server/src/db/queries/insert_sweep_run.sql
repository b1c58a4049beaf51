INSERT OR IGNORE INTO sweep_runs (sweep_id, run_id, point, reused) VALUES (?1, ?2, ?3, ?4)
