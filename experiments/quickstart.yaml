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
---
# A minute-scale predictor ablation on the synthetic group crowds (the paper's
# Table I rows SCG and full model, far from converged): each run makes (or finds in
# the cache) a small crowd dataset with its own seed, trains two short epochs and
# scores the test split, including how well hyperedges match the true groups (ARI).
name: predictor-scg-vs-full
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { seed: 0, crowd: { train_cases: 200, val_cases: 50, test_cases: 50 } }
  train: { epochs: 2, max_batches_per_epoch: 20 }
grid: { model.preset: [scg, full] }
seeds: [0]
table:
  rows: [model.preset]
  metrics: [test_min_ade, test_min_fde, ari, val_best_min_ade, train_seconds]
