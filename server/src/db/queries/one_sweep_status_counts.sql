-- Sweep ?1's runs counted by status.
SELECT r.status, COUNT(*) AS n FROM sweep_runs sr JOIN runs r ON r.id = sr.run_id
WHERE sr.sweep_id = ?1 GROUP BY r.status
