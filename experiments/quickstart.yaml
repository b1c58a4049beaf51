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
  metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct, human_cr_pct, obstacle_cr_pct]
---
# The predictor's two ends of Table II on the synthetic group crowds this project
# generates itself (60 / 10 / 20 cases): SCG (static pairwise graph) against the full
# model (DCG + DHG + SM + SH + SP, with our one-hyperedge-per-node memberships and
# L_IM: README "Predictor"), three seeds each (each seed its own generated crowds).
# Quickstart scale, about two minutes on two cores: MLP and GRU widths 32 instead of
# the paper's 128, 16 epochs of at most 12 batches with the learning rate decayed by
# 0.96 per epoch instead of 0.85 (the epochs are short), a prediction period of 4
# frames instead of the synthetic preset's 1 (3 re-inferences per rollout instead of
# 12), validation on one batch. At this scale the full model's dynamic parts have too
# few steps to pay off: figures are not the paper's (see BENCHMARKS.md).
name: predictor-synthetic
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { crowd: { train_cases: 60, val_cases: 10, test_cases: 20 } }
  model: { hidden: 32, gru_hidden: 32, prediction_period: 4 }
  train: { epochs: 16, max_batches_per_epoch: 12, max_val_batches: 1, lr_decay: 0.96 }
  eval: { max_batches: 10 }
grid: { model.preset: [scg, full] }
seeds: [0, 1, 2]
table:
  rows: [model.preset]
  metrics: [test_min_ade, test_min_fde, ari, groups_found, train_seconds]
