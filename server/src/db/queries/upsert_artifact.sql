INSERT INTO artifacts (run_id, name, sha256, size, attempt, created_at)
VALUES (?1, ?2, ?3, ?4, ?5, ?6)
ON CONFLICT (run_id, name) DO UPDATE
SET sha256 = excluded.sha256, size = excluded.size, attempt = excluded.attempt, created_at = excluded.created_at
