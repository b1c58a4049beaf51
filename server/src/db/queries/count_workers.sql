-- Workers registered now.
SELECT COUNT(*) FROM workers
