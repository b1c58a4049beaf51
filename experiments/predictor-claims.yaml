# Does the paper's ordering of Table I hold, SCG < DCG+DHG < full (dynamic relations
# help; the regularizers help on top), by more than the spread of three seeds? Each
# model trained with early stopping, the rule fixed before any of these runs: at most
# 16 epochs (synthetic) or 12 (ETH-UCY), the first quarter the warm-up on the static
# pairwise graph, training stops 3 epochs after the best validation minADE20
# (`train.patience: 3`) and the best validation epoch is the one scored on test.
# Every variant with a group branch carries our memberships (one hyperedge per node and
# L_IM, README "Predictor"), so full against DCG+DHG compares the regularizers SM, SH
# and SP. BENCHMARKS.md ("The paper's claims for the predictor") has the figures.
#
# First: the synthetic group crowds (200 / 50 / 50 generated cases, each seed its own),
# the paper's widths, prediction period 4, at most 20 batches an epoch, validation on 5
# batches, test on 10 batches of 16 windows.
#   relnav table predictor-claims-synthetic --rows model.preset --metric test_min_ade,test_min_fde,ari,epochs_trained
name: predictor-claims-synthetic
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { crowd: { train_cases: 200, val_cases: 50, test_cases: 50 } }
  model: { prediction_period: 4 }
  train: { epochs: 16, patience: 3, max_batches_per_epoch: 20, max_val_batches: 5 }
  eval: { max_batches: 10 }
grid: { model.preset: [scg, dcg_dhg, full] }
seeds: [0, 1, 2]
table:
  rows: [model.preset]
  metrics: [test_min_ade, test_min_fde, ari, groups_found, val_best_epoch, epochs_trained, train_seconds]
---
# Then two ETH-UCY leave-one-scene-out splits, eth and hotel (the first two of Table I,
# chosen before running), at Table I's settings in experiments/predictor-eth-ucy.yaml
# (batch 32, Adam 1e-3 decayed by 0.85 per epoch, validation on 8 batches of 16 windows
# from the training scenes, the sampling sigma picked on them), with early stopping.
#   relnav table predictor-claims-eth-ucy --rows model.preset --cols dataset.split --metric test_min_ade,test_min_fde
name: predictor-claims-eth-ucy
kind: predict.train
base:
  dataset: { name: eth_ucy }
  train: { epochs: 12, patience: 3, max_val_batches: 8 }
  eval: { samples: 20, output_sigma_candidates: [0.02, 0.05, 0.1, 0.2, 0.4] }
grid:
  dataset.split: [eth, hotel]
  model.preset: [scg, dcg_dhg, full]
seeds: [0, 1, 2]
table:
  rows: [model.preset]
  cols: dataset.split
  metrics: [test_min_ade, test_min_fde, test_difficult_min_ade, test_difficult_min_fde, val_best_epoch, epochs_trained, train_seconds]
