INSERT INTO results (run_id, attempt_id, result, created_at) VALUES (?1, ?2, ?3, ?4)
ON CONFLICT (run_id) DO UPDATE SET attempt_id = excluded.attempt_id, result = excluded.result, created_at = excluded.created_at
