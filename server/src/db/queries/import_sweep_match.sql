-- Sweeps an imported sweep may be: the same name and kind (the spec is compared after).
SELECT id, spec FROM sweeps WHERE name = ?1 AND kind = ?2 ORDER BY id
