UPDATE runs
SET status = 'queued', attempts = 0, not_before = 0, cancel_requested = 0, last_error = NULL,
    finished_at = NULL, progress = 0, phase = NULL, updated_at = ?2
WHERE id = ?1 AND status IN ('failed', 'dead', 'cancelled')
