# The paper's Tables III-V (experiments/paper-tables.yaml) at a budget two-core
# machines can keep: every run is the full model (our memberships, predict.train
# revision 3), 12 epochs of at most 40 batches of 32 windows (1,280 of NBA's 4,937 and
# SDD's 4,860 training windows an epoch), the first quarter the warm-up on the static
# pairwise graph, stopped 3 epochs after the best validation minADE20 on 8 batches, the
# best validation epoch scored on 20 test batches (320 windows), K = 20, seeds 0-2.
# About 3 minutes a run on one thread (an NBA run of 6 epochs took 85 s, 2026-12-21),
# 45 runs. The paper trains far longer: these tables show the trends at this budget, not
# the paper's numbers. Bundle: experiments/results/paper-tables-small (all three sweeps).
#   relnav table table4-nba-hyperedges-small --rows model.max_hyperedges --metric test_min_ade,test_min_fde
#
# Table III: the full model on SDD (pixels) and NBA (metres). The NBA data here is the
# SocialVAE release, not GroupNet's split: not comparable number for number.
name: table3-sdd-nba-small
kind: predict.train
base:
  model: { preset: full }
  train: { epochs: 12, patience: 3, max_batches_per_epoch: 40, max_val_batches: 8 }
  eval: { max_batches: 20 }
grid:
  dataset.name: [sdd, nba]
seeds: [0, 1, 2]
table:
  rows: [dataset.name]
  metrics: [test_min_ade, test_min_fde, val_best_epoch, epochs_trained, train_seconds]
---
# Table IV: the number of hyperedges M on NBA.
name: table4-nba-hyperedges-small
kind: predict.train
base:
  dataset: { name: nba }
  model: { preset: full }
  train: { epochs: 12, patience: 3, max_batches_per_epoch: 40, max_val_batches: 8 }
  eval: { max_batches: 20 }
grid:
  model.max_hyperedges: [2, 5, 11, 20, 30, 40, 110]
seeds: [0, 1, 2]
table:
  rows: [model.max_hyperedges]
  metrics: [test_min_ade, test_min_fde, val_best_epoch, epochs_trained, train_seconds]
---
# Table V: the number of edge types on NBA, "no relation" included (1 is refused: the
# decoder would have no edge function).
name: table5-nba-types-small
kind: predict.train
base:
  dataset: { name: nba }
  model: { preset: full }
  train: { epochs: 12, patience: 3, max_batches_per_epoch: 40, max_val_batches: 8 }
  eval: { max_batches: 20 }
grid:
  model.edge_types: [2, 3, 4, 5, 6, 7]
seeds: [0, 1, 2]
table:
  rows: [model.edge_types]
  metrics: [test_min_ade, test_min_fde, val_best_epoch, epochs_trained, train_seconds]
