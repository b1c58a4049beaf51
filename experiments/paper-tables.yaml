# The paper's Tables I-V as sweeps, one document each.
#
# Table I (and Table II, the difficult subset, from the same runs): every ablation on
# the five ETH-UCY leave-one-scene-out splits, three seeds each.
# 8 presets x 5 splits x 3 seeds = 120 runs. At the speed measured in BENCHMARKS.md
# (a full-model epoch on eth is about 4 minutes on 2 threads) this is days of worker
# time: run it on many workers, or cut `train.epochs` / `seeds` for a first look.
#   relnav table SWEEP --rows model.preset --cols dataset.split --metric test_min_ade,test_min_fde
#   relnav table SWEEP --rows model.preset --cols dataset.split --metric test_difficult_min_ade,test_difficult_min_fde
name: table1-eth-ucy
kind: predict.train
base:
  dataset: { name: eth_ucy }
  train: { epochs: 50 }
  eval: { samples: 20 }
grid:
  model.preset: [scg, shg, scg_shg, dcg_dhg, dcg_dhg_sm, dcg_dhg_sm_sh, equal_attention, full]
  dataset.split: [eth, hotel, univ, zara1, zara2]
seeds: [0, 1, 2]
table:
  rows: [model.preset]
  cols: dataset.split
  metrics: [test_min_ade, test_min_fde]
---
# The paper's Table III: the full model on SDD (pixels) and NBA. The NBA data here is
# the SocialVAE release, not GroupNet's split: not comparable number for number.
name: table3-sdd-nba
kind: predict.train
base:
  model: { preset: full }
  train: { epochs: 50 }
grid:
  dataset.name: [sdd, nba]
seeds: [0, 1, 2]
table:
  rows: [dataset.name]
  metrics: [test_min_ade, test_min_fde]
---
# The paper's Table IV: the number of hyperedges M on NBA (full model).
name: table4-nba-hyperedges
kind: predict.train
base:
  dataset: { name: nba }
  model: { preset: full }
  train: { epochs: 50 }
grid:
  model.max_hyperedges: [2, 5, 11, 20, 30, 40, 110]
seeds: [0, 1, 2]
table:
  rows: [model.max_hyperedges]
  metrics: [test_min_ade, test_min_fde]
---
# The paper's Table V: the number of edge types on NBA (full model). Counts include
# "no relation", as the paper's (its best, 3, is the NBA default); 1 type is refused
# here, since the decoder would have no edge function. Hyperedge types stay at 3: a
# grid is a product, so vary `model.hyperedge_types` in a sweep of its own.
name: table5-nba-types
kind: predict.train
base:
  dataset: { name: nba }
  model: { preset: full }
  train: { epochs: 50 }
grid:
  model.edge_types: [2, 3, 4, 5, 6, 7]
seeds: [0, 1, 2]
table:
  rows: [model.edge_types]
  metrics: [test_min_ade, test_min_fde]
