-- The benchmark fixture's worker, ?1 its id, host and code version.
INSERT OR IGNORE INTO workers (id, host, cores, code_version, kinds, registered_at, last_seen_at)
VALUES (?1, ?1, 2, ?1, '[]', 0, 0)
