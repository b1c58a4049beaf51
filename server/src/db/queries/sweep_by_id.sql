-- Sweep ?1 with its spec.
SELECT id, name, kind, created_at, cancelled_at, spec FROM sweeps WHERE id = ?1
