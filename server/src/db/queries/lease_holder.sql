-- The attempt number of a lease, only while that token still holds it.
SELECT attempts, max_attempts, cancel_requested FROM runs
WHERE id = ?1 AND lease_token = ?2 AND status = 'leased'
