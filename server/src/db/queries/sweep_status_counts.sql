-- Each sweep's runs counted by status.
SELECT sr.sweep_id, r.status, COUNT(*) AS n FROM sweep_runs sr JOIN runs r ON r.id = sr.run_id
GROUP BY sr.sweep_id, r.status
