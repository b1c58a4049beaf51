SELECT b.data, a.sha256 FROM artifacts a JOIN blobs b ON b.sha256 = a.sha256
WHERE a.run_id = ?1 AND a.name = ?2
