UPDATE runs SET status = 'cancelled', updated_at = ?2, finished_at = ?2, last_error = 'cancelled'
WHERE id = ?1 AND status = 'queued'
