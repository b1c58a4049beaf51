-- What an alias would name: the run's kind and status, and whether it holds the
-- artifact the prediction endpoint serves (?2).
SELECT r.kind, r.status,
       EXISTS (SELECT 1 FROM artifacts a WHERE a.run_id = r.id AND a.name = ?2) AS has_artifact
FROM runs r WHERE r.id = ?1
