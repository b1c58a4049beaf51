# The relational predictors the navigator reads (Table VI's rows
# "Ours" and "Ours w/o DHG + GR", and CrowdNav++'s row, whose GST is replaced here by
# the same pairwise-only predictor). Trained on this simulator's own crowd at the
# environment's step and lengths: frames every 0.25 s (record_stride 1, the env's dt),
# 5 observed (env.history_len) and 5 predicted (env.predict_steps), the env's default
# scenario and world. Then name a run's checkpoint in nav.train:
#   forecast: { kind: learned, checkpoint: { run: ID, artifact: checkpoint.best.bpk } }
name: nav-forecasters
kind: predict.train
base:
  dataset: { name: synthetic, obs_len: 5, pred_len: 5 }
  generate: { crowd: { record_stride: 1 } }
  model: { preset: full }
grid:
  # dynamic: the full model (DCG + DHG + SM + SH + SP); none: pairwise relations only.
  model.group: [dynamic, none]
seeds: [0]
table:
  rows: [model.group]
  metrics: [test_min_ade, test_min_fde, ari, train_seconds]
