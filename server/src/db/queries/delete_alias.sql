-- Removes an alias; the run it named and its artifacts are untouched.
DELETE FROM model_aliases WHERE name = ?1
