INSERT OR IGNORE INTO run_deps (run_id, depends_on) VALUES (?1, ?2)
