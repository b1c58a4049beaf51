# Do the full model's hyperedges find the true groups of the
# synthetic crowds? ARI of each test window's argmax memberships against the groups
# (result `ari`; `val_ari` per epoch), at the paper's width (MLPs and GRUs of 128).
# Prediction period 4 instead of the synthetic preset's 1 (3 relational steps, about 3x
# faster; the ARI is scored at the first step either way), 200 / 50 / 50 generated
# cases, 10 epochs of at most 20 batches (2 of warm-up). Rows:
#   independent, 0   the paper's model (Bernoulli memberships, no term on them)
#   one_of, 0        each node in one hyperedge (a softmax over the M hyperedges)
#   one_of, 1 / 10 / 30   plus L_IM, minus the node-hyperedge mutual information
#                    (model.membership_information_weight; not in the paper)
# BENCHMARKS.md ("Groups found on the synthetic crowds") has the figures and curves.
#   relnav table SWEEP --rows model.membership,model.membership_information_weight --metric ari,test_min_ade
name: groups-synthetic
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { crowd: { train_cases: 200, val_cases: 50, test_cases: 50 } }
  model: { preset: full, prediction_period: 4 }
  train: { epochs: 10, warmup_epochs: 2, max_batches_per_epoch: 20, max_val_batches: 5 }
  eval: { max_batches: 5 }
grid:
  model.membership: [independent, one_of]
  model.membership_information_weight: [0.0, 1.0, 10.0, 30.0]
seeds: [0]
table:
  rows: [model.membership, model.membership_information_weight]
  metrics: [ari, test_min_ade, test_min_fde, test_min_ade_1, train_seconds]
---
# The same question at a longer budget: 1,000 generated training cases (50 / 50 for
# validation and test), 16 epochs of at most 20 batches, the learning rate decayed by
# 0.9 per epoch. L_IM at 0 (the paper) or 30 (the weight validation ARI picked in the
# sweep above), each membership form, three seeds.
name: groups-synthetic-longer
kind: predict.train
base:
  dataset: { name: synthetic }
  generate: { crowd: { train_cases: 1000, val_cases: 50, test_cases: 50 } }
  model: { preset: full, prediction_period: 4 }
  train: { epochs: 16, warmup_epochs: 2, lr_decay: 0.9, max_batches_per_epoch: 20, max_val_batches: 5 }
  eval: { max_batches: 5 }
grid:
  model.membership: [independent, one_of]
  model.membership_information_weight: [0.0, 30.0]
seeds: [0, 1, 2]
table:
  rows: [model.membership, model.membership_information_weight]
  metrics: [ari, test_min_ade, test_min_fde, test_min_ade_1, train_seconds]
