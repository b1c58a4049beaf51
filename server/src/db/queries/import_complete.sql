-- A queued run completed by an imported result: its attempts are the bundle's appended.
UPDATE runs
SET status = 'succeeded', progress = 1, last_error = NULL, attempts = attempts + ?2,
    updated_at = ?3, finished_at = ?4
WHERE id = ?1 AND status = 'queued'
