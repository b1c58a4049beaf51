-- Whether sweep ?1 exists (its id).
SELECT id FROM sweeps WHERE id = ?1
