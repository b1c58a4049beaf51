-- One alias.
SELECT name, run_id, created_at, updated_at FROM model_aliases WHERE name = ?1
