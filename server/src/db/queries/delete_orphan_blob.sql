-- Drops a blob that no artifact points at any more (a checkpoint replaced by a
-- newer one), so a long run's periodic uploads keep one copy, not every one.
-- Uses the artifacts_sha256 index.
DELETE FROM blobs WHERE sha256 = ?1 AND NOT EXISTS (SELECT 1 FROM artifacts WHERE sha256 = ?1)
