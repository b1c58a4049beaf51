-- The run an imported run is matched to: same (kind, config hash, seed), preferring one
-- submission would reuse (queued, leased, succeeded), then the newest; with what it
-- holds (artifacts, metric points) and whether every attempt of it was imported (nothing
-- ran here since), so an import cut short can finish its series.
SELECT id, status, attempts,
       (SELECT COUNT(*) FROM artifacts a WHERE a.run_id = runs.id) AS artifacts,
       (SELECT COUNT(*) FROM metrics m WHERE m.run_id = runs.id) AS points,
       NOT EXISTS (SELECT 1 FROM attempts t WHERE t.run_id = runs.id AND t.lease_token NOT LIKE 'imported-%')
           AS only_imported
FROM runs
WHERE kind = ?1 AND config_hash = ?2 AND seed = ?3
ORDER BY status IN ('queued', 'leased', 'succeeded') DESC, id DESC
LIMIT 1
