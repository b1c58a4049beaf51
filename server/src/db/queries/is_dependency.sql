-- Whether run ?1 depends on run ?2.
SELECT depends_on FROM run_deps WHERE run_id = ?1 AND depends_on = ?2
