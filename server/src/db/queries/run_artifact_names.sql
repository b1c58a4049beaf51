-- The names of run ?1's artifacts.
SELECT name FROM artifacts WHERE run_id = ?1 ORDER BY name
