UPDATE attempts SET outcome = ?3, error = ?4, ended_at = ?5
WHERE run_id = ?1 AND lease_token = ?2 AND outcome = 'running'
RETURNING id
