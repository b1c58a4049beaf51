-- The stage a leased run reports it is in (generate, warm-start, train, validate,
-- test); `progress` is the fraction of that stage done. NULL when the run names none,
-- before its first heartbeat, and once it succeeded.
ALTER TABLE runs ADD COLUMN phase TEXT;
