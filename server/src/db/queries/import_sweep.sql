-- A sweep from a bundle, with its submission and cancellation times.
INSERT INTO sweeps (name, kind, spec, created_at, cancelled_at) VALUES (?1, ?2, ?3, ?4, ?5) RETURNING id
