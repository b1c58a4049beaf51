INSERT INTO sweeps (name, kind, spec, created_at) VALUES (?1, ?2, ?3, ?4) RETURNING id
