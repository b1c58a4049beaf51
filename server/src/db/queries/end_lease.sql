-- Ends a lease with a new status; not_before delays the next claim (backoff).
UPDATE runs
SET status = ?3, lease_token = NULL, lease_expires_at = NULL, worker_id = NULL,
    not_before = ?4, last_error = ?5, updated_at = ?6,
    finished_at = CASE WHEN ?3 IN ('failed', 'dead', 'cancelled') THEN ?6 ELSE NULL END,
    attempts = attempts - ?7
WHERE id = ?1 AND lease_token = ?2 AND status = 'leased'
