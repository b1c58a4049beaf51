-- Every sweep, newest first.
SELECT id, name, kind, created_at, cancelled_at FROM sweeps ORDER BY id DESC
