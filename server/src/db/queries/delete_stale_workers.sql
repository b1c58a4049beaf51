-- Workers unseen since ?1 that hold no lease: gone (their attempts keep their names).
DELETE FROM workers WHERE last_seen_at < ?1
  AND id NOT IN (SELECT worker_id FROM runs WHERE status = 'leased' AND worker_id IS NOT NULL)
