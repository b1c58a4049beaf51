-- How many of the runs in the JSON array ?2 run ?1 depends on.
SELECT COUNT(*) FROM run_deps WHERE run_id = ?1 AND depends_on IN (SELECT value FROM json_each(?2))
