SELECT id FROM runs
WHERE kind = ?1 AND config_hash = ?2 AND seed = ?3 AND status IN ('queued', 'leased', 'succeeded')
ORDER BY id DESC LIMIT 1
