# README command 1 (`relnav quickstart`) runs every sweep of this file.
#
# The paper's rule-based navigation baselines (Table VI, rows ORCA and DSOA) on the
# 500 seeded test cases of the group crowd scenario, three run seeds each.
name: nav-baselines
kind: nav.eval
base: { episodes: 500 }
grid: { policy: [orca, dsoa] }
seeds: [0, 1, 2]
table:
  rows: [policy]
  metrics: [sr_pct, cr_pct, obstacle_cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct]
