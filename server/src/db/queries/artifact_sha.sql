-- The blob an artifact of a run points at now, if it exists.
SELECT sha256 FROM artifacts WHERE run_id = ?1 AND name = ?2
