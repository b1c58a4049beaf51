-- Attempts imported from a result bundle ran on another coordinator's workers, which
-- this one has no row for: their worker's name is kept here (NULL for local attempts,
-- whose name the workers table holds).
ALTER TABLE attempts ADD COLUMN worker_name TEXT;
