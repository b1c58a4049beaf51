# The paper's Table I (overall) and Table II (difficult) for three of its rows, SCG (the
# static pairwise graph), DCG+DHG (dynamic graph and hypergraph, no regularizers) and the
# full model (DCG + DHG + SM + SH + SP), on the five ETH-UCY leave-one-scene-out splits,
# at the budget one 2-core machine affords inside a working session: 8 epochs (the
# dynamic models' first 2 are the warm-up on the static pairwise graph), batch 32, Adam
# 1e-3 decayed by 0.85 per epoch, validation on 8 batches of 16 windows per epoch, one
# seed. After training, the best validation epoch's checkpoint picks the sampling sigma
# on the same validation windows (means or one of five sigmas, never on test) and is
# scored on the whole left-out scene with K = 20 (per-agent minimum) and K = 1.
# The paper trains for 10k epochs; BENCHMARKS.md prints these figures beside its own.
#   relnav table predictor-eth-ucy --rows model.preset --cols dataset.split --metric test_min_ade,test_min_fde
#   relnav table predictor-eth-ucy --rows model.preset --cols dataset.split --metric test_difficult_min_ade,test_difficult_min_fde
name: predictor-eth-ucy
kind: predict.train
base:
  dataset: { name: eth_ucy }
  train: { epochs: 8, max_val_batches: 8 }
  eval: { samples: 20, output_sigma_candidates: [0.02, 0.05, 0.1, 0.2, 0.4] }
grid:
  dataset.split: [eth, hotel, univ, zara1, zara2]
  model.preset: [scg, dcg_dhg, full]
seeds: [0]
table:
  rows: [model.preset]
  cols: dataset.split
  metrics: [test_min_ade, test_min_fde, test_difficult_min_ade, test_difficult_min_fde, test_min_ade_1, train_seconds]
