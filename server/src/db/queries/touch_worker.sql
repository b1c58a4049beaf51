UPDATE workers SET last_seen_at = ?2 WHERE id = ?1
