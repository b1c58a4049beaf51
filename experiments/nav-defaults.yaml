# The navigator at nav.train's defaults (revision 3: compact network with clearances,
# constant-velocity forecasts, a two-round DAgger warm start from DSOA, PPO at lr 1e-4
# with timeouts bootstrapped, the best policy of the validation checks kept, 2e6 env
# steps), three seeds, each scored on the 500 test episodes with mean actions. Every
# default was chosen on validation cases (experiments/nav-learning.yaml); this is the
# first time the test cases are played.
# Targets: SR >= 90 %, CR <= 5 %, TR <= 5 % (DSOA in this simulator: 85.6 / 10.2 / 4.2;
# the paper's RL (constant velocity) row: SR 84.11 %), each run under 30 minutes on a
# 2-thread worker of an otherwise idle two-core machine (the attempt's wall time, warm
# start included: relnav status SWEEP).
#   relnav table nav-defaults --rows forecast.kind --metric sr_pct,cr_pct,tr_pct,nt_s,pl_m,itr_pct,sd_m,gi_pct
name: nav-defaults
kind: nav.train
base: {}
seeds: [0, 1, 2]
requires: { cpus: 2 }
table:
  rows: [forecast.kind]
  metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct, mean_return, selected_env_steps, selected_val_sr_pct, warm_start_env_steps, train_seconds]
