# The relational predictors the navigator reads (Table VI's rows
# "Ours" and "Ours w/o DHG + GR", and CrowdNav++'s row, whose GST is replaced here by
# the same pairwise-only predictor). Trained on this simulator's own crowd at the
# environment's step and lengths: frames every 0.25 s (record_stride 1, the env's dt),
# 5 observed (env.history_len) and 5 predicted (env.predict_steps), the env's default
# scenario and world. Then name a run's checkpoint in nav.train:
#   forecast: { kind: learned, checkpoint: { run: ID, artifact: checkpoint.best.bpk } }
# Budget: the synthetic claims sweep's (experiments/predictor-claims.yaml: 200 / 50 / 50
# cases, at most 16 epochs of 20 batches, stopped 3 epochs after the best validation
# epoch), about 10 minutes a run on two cores.
name: nav-forecasters
kind: predict.train
base:
  dataset: { name: synthetic, obs_len: 5, pred_len: 5 }
  generate: { crowd: { record_stride: 1, train_cases: 200, val_cases: 50, test_cases: 50 } }
  model: { preset: full }
  train: { epochs: 16, patience: 3, max_batches_per_epoch: 20, max_val_batches: 5 }
  eval: { max_batches: 10 }
grid:
  # dynamic: the full model (DCG + DHG + SM + SH + SP); none: pairwise relations only.
  model.group: [dynamic, none]
seeds: [0]
table:
  rows: [model.group]
  metrics: [test_min_ade, test_min_fde, ari, train_seconds]
