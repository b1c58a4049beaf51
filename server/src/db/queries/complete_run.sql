UPDATE runs
SET status = 'succeeded', lease_token = NULL, lease_expires_at = NULL, progress = 1, phase = NULL,
    last_error = NULL, updated_at = ?3, finished_at = ?3
WHERE id = ?1 AND lease_token = ?2 AND status = 'leased' AND cancel_requested = 0
RETURNING attempts
