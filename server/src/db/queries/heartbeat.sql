UPDATE runs SET lease_expires_at = ?3, progress = ?4, updated_at = ?5, phase = ?6
WHERE id = ?1 AND lease_token = ?2 AND status = 'leased'
RETURNING cancel_requested, worker_id
