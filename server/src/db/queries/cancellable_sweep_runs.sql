-- Runs of the sweep that no other live sweep shares: cancelling a sweep never
-- stops a run another sweep reused.
SELECT sr.run_id FROM sweep_runs sr
WHERE sr.sweep_id = ?1 AND NOT EXISTS (
    SELECT 1 FROM sweep_runs other JOIN sweeps s ON s.id = other.sweep_id
    WHERE other.run_id = sr.run_id AND other.sweep_id <> ?1 AND s.cancelled_at IS NULL)
