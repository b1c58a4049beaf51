-- Before stale workers (unseen since ?1, holding no lease) are forgotten, their names
-- move to their attempts, which show them.
UPDATE attempts SET worker_name = (SELECT name FROM workers w WHERE w.id = attempts.worker_id)
WHERE worker_name IS NULL AND worker_id IN (
    SELECT id FROM workers WHERE last_seen_at < ?1
      AND id NOT IN (SELECT worker_id FROM runs WHERE status = 'leased' AND worker_id IS NOT NULL))
