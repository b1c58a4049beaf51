-- What a result table of the sweep ?1 can be built from, as two JSON arrays: the
-- keys of its spec's grid in the spec's order, and the distinct names of numeric
-- values under $.metrics in its succeeded runs' results, sorted. No row when the
-- sweep does not exist. CROSS JOIN fixes the join order so the runs are found
-- from the sweep's own rows (sweep_runs' primary key), never by scanning every
-- succeeded run of the database by status.
SELECT
    (SELECT json_group_array(grid.key ORDER BY grid.id) FROM json_each(s.spec, '$.grid') AS grid) AS config_paths,
    (SELECT json_group_array(DISTINCT metric.key ORDER BY metric.key)
     FROM sweep_runs sr
     CROSS JOIN runs r ON r.id = sr.run_id
     CROSS JOIN results res ON res.run_id = r.id
     CROSS JOIN json_each(res.result, '$.metrics') AS metric
     WHERE sr.sweep_id = s.id AND r.status = 'succeeded' AND metric.type IN ('integer', 'real')) AS metrics
FROM sweeps s
WHERE s.id = ?1
