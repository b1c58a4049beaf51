-- A queued run given an exported attempt's state (checkpoint, series): its attempts
-- there count as attempts here, as after a lost lease.
UPDATE runs SET attempts = attempts + ?2, updated_at = ?3 WHERE id = ?1 AND status = 'queued'
