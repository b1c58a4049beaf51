-- A blob that no artifact points at any more is deleted when its artifact is
-- replaced (a run's periodic checkpoint); this index makes that check a lookup.
CREATE INDEX artifacts_sha256 ON artifacts (sha256);
