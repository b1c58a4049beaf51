-- The runs run ?1 depends on.
SELECT depends_on FROM run_deps WHERE run_id = ?1 ORDER BY depends_on
