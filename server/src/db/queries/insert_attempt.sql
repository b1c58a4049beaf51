INSERT INTO attempts (run_id, number, worker_id, lease_token, code_version, started_at)
VALUES (?1, ?2, ?3, ?4, (SELECT code_version FROM workers WHERE id = ?3), ?5)
