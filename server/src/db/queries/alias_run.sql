-- The run an alias names now.
SELECT run_id FROM model_aliases WHERE name = ?1
