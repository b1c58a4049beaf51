INSERT OR IGNORE INTO blobs (sha256, size, data) VALUES (?1, ?2, ?3)
