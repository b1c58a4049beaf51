INSERT INTO workers (id, host, cores, code_version, kinds, registered_at, last_seen_at)
VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?6)
