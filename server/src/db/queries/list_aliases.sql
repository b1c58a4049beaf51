-- Every alias, by name.
SELECT name, run_id, created_at, updated_at FROM model_aliases ORDER BY name
