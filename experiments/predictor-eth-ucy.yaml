# The paper's Table I on two ETH-UCY scenes, at the scale a 2-core machine affords:
# SCG (the static pairwise graph) against the full model (DCG + DHG + SM + SH + SP)
# on the eth and hotel leave-one-scene-out splits. 12 epochs (the first 3 the warm-up
# of the full model), validation on 8 batches of 16 windows per epoch, test on the
# whole left-out scene with K = 20 samples. The paper trains far longer; see
# BENCHMARKS.md for the figures this printed beside Table I.
name: predictor-eth-ucy
kind: predict.train
base:
  dataset: { name: eth_ucy }
  train: { epochs: 12, max_val_batches: 8 }
  eval: { samples: 20 }
grid:
  dataset.split: [eth, hotel]
  model.preset: [scg, full]
seeds: [0]
table:
  rows: [dataset.split]
  cols: model.preset
  metrics: [test_min_ade, test_min_fde, test_difficult_min_ade, test_difficult_min_fde, train_seconds]
