# The paper's Fig. 7 (a, b) on the synthetic group crowds this project generates: the
# ablations' validation minADE20 over training epochs (a; mean and spread over three
# seeds) and test minADE20 over the prediction horizon (b), for SCG, SHG, SCG+SHG,
# DCG+DHG, DCG+DHG+SM, DCG+DHG+SM+SH and the full model. A budget one 2-core machine
# affords beside Table I in one session (about half an hour for the 21 runs on two
# 1-thread workers): MLP and GRU widths 64 (the paper's 128), 1,000 / 50 / 50
# generated cases (the paper's 5,000 training cases), 20 epochs of at most 20 batches
# (2 of warm-up) with the learning rate decayed by 0.9 per epoch, prediction period 4
# (3 re-inferences per rollout), validation on 4 batches, test on 5.
#   relnav table fig7-synthetic --rows model.preset --metric test_min_ade,test_min_fde,ari
#   relnav plot RUN_IDS... --over-seeds --server URL --out figures/   # val-min-ade (a), min-ade-by-horizon (b)
name: fig7-synthetic
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { crowd: { train_cases: 1000, val_cases: 50, test_cases: 50 } }
  model: { hidden: 64, gru_hidden: 64, prediction_period: 4 }
  train: { epochs: 20, warmup_epochs: 2, lr_decay: 0.9, max_batches_per_epoch: 20, max_val_batches: 4 }
  eval: { max_batches: 5 }
grid:
  model.preset: [scg, shg, scg_shg, dcg_dhg, dcg_dhg_sm, dcg_dhg_sm_sh, full]
seeds: [0, 1, 2]
table:
  rows: [model.preset]
  metrics: [test_min_ade, test_min_fde, test_min_ade_1, ari, train_seconds]
