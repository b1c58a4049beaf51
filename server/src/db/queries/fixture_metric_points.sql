-- Points of metric ?2 at steps 0..?3 for every run of sweep ?1: a deterministic saw-tooth
-- in [0, 1) (the benchmark fixture).
WITH RECURSIVE seq(x) AS (SELECT 0 UNION ALL SELECT x + 1 FROM seq WHERE x + 1 < ?3)
INSERT INTO metrics (run_id, attempt, step, name, value)
SELECT s.run_id, 1, seq.x, ?2, ((s.run_id * 31 + seq.x) % 977) / 977.0
FROM sweep_runs s, seq WHERE s.sweep_id = ?1 ORDER BY s.run_id, seq.x
