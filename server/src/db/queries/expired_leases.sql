SELECT id, lease_token, attempts, max_attempts, cancel_requested FROM runs
WHERE status = 'leased' AND lease_expires_at < ?1
