SELECT outcome FROM attempts WHERE run_id = ?1 AND lease_token = ?2
