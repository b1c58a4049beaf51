# Screening the learner's settings for fast learning per env step (compact network,
# constant-velocity forecasts, the default reward), chosen on the validation cases only:
# each run ends with 200 validation episodes (`train.eval_cases: val`), never the test
# cases Table VI reports. Short runs; the settings that win here are run to 2e6 env steps
# with three seeds before they become defaults.
#   relnav table nav-learning-lr-std --rows ppo.lr --cols policy.log_std_init --metric sr_pct,cr_pct,tr_pct,mean_return
# Stages 1-11 ran at nav.train revision 2 (stage 12 at revision 3), whose defaults were CrowdNav++'s learner (lr
# 4e-5, terminal timeouts, no warm start, no selection, offsets in the entity rows); each
# base below names every setting the revision-3 defaults (chosen from these stages) would
# otherwise change, so resubmitting a stage reruns it.
# Stage 1: the step size and the initial noise (CrowdNav++: lr 4e-5, log-std 0, which
# over 2e6 env steps moved the entropy from 2.84 to 2.6 only).
name: nav-learning-lr-std
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { time_limit: terminal }
  warm_start: null
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: offsets
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  ppo.lr: [4.0e-5, 3.0e-4]
  policy.log_std_init: [0.0, -1.0]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [ppo.lr], cols: policy.log_std_init, metrics: [sr_pct, cr_pct, tr_pct, mean_return] }
---
# Stage 2: a timeout as a truncation (its state bootstrapped with the critic's value)
# and an entropy bonus, at stage 1's best step size and noise (lr 3e-4, log-std 0; its
# terminal, no-bonus run is stage 1's).
#   relnav table nav-learning-time-limit --rows ppo.time_limit --cols ppo.entropy_coef --metric sr_pct,cr_pct,tr_pct,mean_return
name: nav-learning-time-limit
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 3.0e-4, time_limit: bootstrap }
  warm_start: null
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: offsets
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  ppo.entropy_coef: [0.0, 0.01]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [ppo.time_limit], cols: ppo.entropy_coef, metrics: [sr_pct, cr_pct, tr_pct, mean_return] }
---
# Stage 3: a warm start by behaviour cloning of DSOA (32,000 demonstrated env steps, 10
# epochs), then PPO with timeouts as truncations, at two step sizes and two initial noises
# (a cloned mean under sigma = 1 m/s is a different policy from the teacher's).
#   relnav table nav-learning-warm-start --rows ppo.lr --cols policy.log_std_init --metric sr_pct,cr_pct,tr_pct,mean_return
name: nav-learning-warm-start
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 32000, dagger_rounds: 0, epochs: 10 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: offsets
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  ppo.lr: [1.0e-4, 3.0e-4]
  policy.log_std_init: [0.0, -1.0]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [ppo.lr], cols: policy.log_std_init, metrics: [sr_pct, cr_pct, tr_pct, mean_return] }
---
# Stage 4: the warm start with DAgger rounds (the cloned network drives, DSOA labels what
# it meets: plain cloning reached val SR 13.5 % with mean actions, two rounds 47.5 %),
# 16,000 demonstrated env steps a round, then PPO as stage 3's best (log-std 0).
#   relnav table nav-learning-dagger --rows ppo.lr --cols policy.log_std_init --metric sr_pct,cr_pct,tr_pct,mean_return
name: nav-learning-dagger
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4, epochs: 4 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: offsets
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  ppo.lr: [1.0e-4, 3.0e-4]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [ppo.lr], cols: policy.log_std_init, metrics: [sr_pct, cr_pct, tr_pct, mean_return] }
---
# Stage 5: stage 4's best (DAgger warm start, lr 1e-4, log-std 0, timeouts bootstrapped)
# to 2e6 env steps with three seeds, still scored on the validation cases: the navigator's
# targets are SR >= 90 %, CR <= 5 %, TR <= 5 % at this budget.
#   relnav table nav-learning-2e6 --rows warm_start.teacher --metric sr_pct,cr_pct,tr_pct,mean_return,train_seconds
name: nav-learning-2e6
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4, epochs: 4 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: offsets
  train: { total_env_steps: 2000000, eval_episodes: 200, eval_cases: val, select: null }
seeds: [0, 1, 2]
requires: { cpus: 2 }
table: { rows: [warm_start.teacher], metrics: [sr_pct, cr_pct, tr_pct, mean_return, train_seconds] }
---
# Stage 6: the entity rows' features. Stage 4's best (DAgger warm start, lr 1e-4) with the
# rows as offsets only (CrowdNav++'s) and with each position's clearance beside them (the
# distance to the robot minus both radii), two seeds: stage 4's failures were collisions.
#   relnav table nav-learning-features --rows policy.entity_features --metric sr_pct,cr_pct,human_cr_pct,obstacle_cr_pct,tr_pct,mean_return,warm_start_last_action_mse
name: nav-learning-features
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4, epochs: 4 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  policy.entity_features: [offsets, clearance]
seeds: [0, 1]
requires: { cpus: 2 }
table: { rows: [policy.entity_features], metrics: [sr_pct, cr_pct, human_cr_pct, obstacle_cr_pct, tr_pct, mean_return, warm_start_last_action_mse] }
---
# Stage 7: how well the warm start fits its teacher. Stage 6's clearance rows with the
# DAgger warm start alone, scored before any PPO step (lr 1e-9 and one update of 480 env
# steps), at 4 and 16 epochs a round and two cloning step sizes: the clone's action error
# (0.18 m^2/s^2 at 4 epochs) is the suspected source of the collisions PPO starts from.
#   relnav table nav-learning-clone-fit --rows warm_start.epochs --cols warm_start.lr --metric warm_start_last_action_mse,warm_start_student_sr_pct,sr_pct,cr_pct
name: nav-learning-clone-fit
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-9, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 480, eval_episodes: 200, eval_cases: val, select: null }
grid:
  warm_start.epochs: [4, 16]
  warm_start.lr: [1.0e-3, 3.0e-4]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [warm_start.epochs], cols: warm_start.lr, metrics: [warm_start_last_action_mse, warm_start_student_sr_pct, sr_pct, cr_pct] }
---
# Stage 8: PPO from a better-fitted clone. Stage 7 found the clone under-fitted (16
# epochs a round halve its action error and lift its validation SR before any PPO step);
# stage 6's clearance run with 16 and 32 epochs a round, then PPO as before.
#   relnav table nav-learning-fitted-clone --rows warm_start.epochs --metric sr_pct,cr_pct,tr_pct,mean_return,warm_start_last_action_mse,warm_start_student_sr_pct
name: nav-learning-fitted-clone
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  warm_start.epochs: [16, 32]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [warm_start.epochs], metrics: [sr_pct, cr_pct, tr_pct, mean_return, warm_start_last_action_mse, warm_start_student_sr_pct] }
---
# Stage 9: stage 8's 16-epoch warm start (validation SR 81 %, CR 16 % after 2e5 PPO env
# steps) trained to the targets' budget, 2e6 env steps, three seeds, still scored on the
# validation cases; the final policies are then scored on the test cases by nav.eval.
#   relnav table nav-learning-2e6-fitted --rows warm_start.epochs --metric sr_pct,cr_pct,tr_pct,mean_return
name: nav-learning-2e6-fitted
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 16000, dagger_rounds: 4, epochs: 16 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 2000000, eval_episodes: 200, eval_cases: val, select: null }
seeds: [0, 1, 2]
requires: { cpus: 2 }
table: { rows: [warm_start.epochs], metrics: [sr_pct, cr_pct, tr_pct, mean_return, gi_pct, itr_pct] }
---
# Stage 10: a cheaper warm start. Stage 8's (16,000 demonstrated env steps, 4 DAgger
# rounds, 16 epochs a fit over everything so far) costs about half an hour of the two
# cores, the whole of the 30 minutes a run may take. Fewer demonstrations and rounds,
# the same 16 epochs a fit, then 2e5 PPO env steps as in stage 8, on the validation
# cases; stage 8's run is the (16,000, 4) point. The wall time of each run is its
# attempt's (relnav status SWEEP), on an otherwise idle machine.
#   relnav table nav-learning-cheap-warm-start --rows warm_start.demo_env_steps,warm_start.dagger_rounds --metric sr_pct,cr_pct,tr_pct,warm_start_env_steps
name: nav-learning-cheap-warm-start
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, epochs: 16 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 200000, eval_episodes: 200, eval_cases: val, select: null }
grid:
  warm_start.demo_env_steps: [8000, 16000]
  warm_start.dagger_rounds: [1, 2]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [warm_start.demo_env_steps, warm_start.dagger_rounds], metrics: [sr_pct, cr_pct, tr_pct, mean_return, warm_start_env_steps, warm_start_last_action_mse, warm_start_student_sr_pct] }
---
# Stage 11: keeping what the run reaches. Stage 9's seed 0 peaked at a training SR of
# 90 % near 1M env steps and ended at 65 % (validation SR 68.5 %) at 2M with a constant
# lr of 1e-4. Both runs validate every 400 updates (192,000 env steps) on 100
# validation cases disjoint from the 200 of the final evaluation and keep the best
# policy (train.select); one anneals the learning rate linearly to 0 over the run
# (CleanRL), one keeps it constant. Stage 10's two-round warm start (8,000 demonstrated
# env steps a round, about 4 minutes), 2e6 PPO env steps, seed 0.
# Rule, stated before either run finished: the default schedule is the one whose final policy
# scores the higher SR on the 200 validation episodes (then the lower CR); a tie keeps
# CrowdNav++'s constant rate. Selection is on in both and becomes a default either way.
#   relnav table nav-learning-keep --rows ppo.lr_schedule --metric sr_pct,cr_pct,tr_pct,selected_env_steps,selected_val_sr_pct
#   relnav plot RUN... --metric val_sr_pct,train_sr_pct
name: nav-learning-keep
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap }
  warm_start: { teacher: dsoa, demo_env_steps: 8000, dagger_rounds: 2, epochs: 16 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 2000000, eval_episodes: 200, eval_cases: val, select: { every: 400, episodes: 100 } }
grid:
  ppo.lr_schedule: [constant, linear]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [ppo.lr_schedule], metrics: [sr_pct, cr_pct, tr_pct, mean_return, selected_env_steps, selected_val_sr_pct, gi_pct, itr_pct] }
---
# Stage 12: a bounded actor mean. In stage 11 the unclipped mean's norm grew from 1.9 to
# 7.4 m/s over 2e6 env steps while sigma stayed at 0.9 m/s: the env clips every action
# to v_max, so the policy made its sampled directions precise by outgrowing the noise,
# drove at full speed only (0.99 m/s) and collided more as it trained (validation CR 14 %
# at 576k env steps, 31 % at 2M). policy.mean_bound: 1.0 (v_max) maps the mean into
# the disc the env keeps, so precision has to come from a smaller sigma. Otherwise
# stage 11's linear run (its rule's winner), seed 0, validation cases.
#   relnav table nav-learning-bounded-mean --rows policy.mean_bound --metric sr_pct,cr_pct,tr_pct,selected_env_steps,selected_val_sr_pct
#   relnav plot RUN... --metric val_sr_pct,action_norm,sigma,speed_mps
name: nav-learning-bounded-mean
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap, lr_schedule: linear }
  warm_start: { teacher: dsoa, demo_env_steps: 8000, dagger_rounds: 2, epochs: 16 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 2000000, eval_episodes: 200, eval_cases: val, select: { every: 400, episodes: 100 } }
grid:
  policy.mean_bound: [1.0]
seeds: [0]
requires: { cpus: 2 }
table: { rows: [policy.mean_bound], metrics: [sr_pct, cr_pct, tr_pct, mean_return, selected_env_steps, selected_val_sr_pct, gi_pct, itr_pct] }
---
# Stage 13: stage 12 on three seeds. Stage 12's bounded mean (seed 0) passed its rule
# (validation SR 89.5 / CR 7.0 % against 89.0 / 8.5 % unbounded), one seed. Both arms on
# seeds 0-2; seed 0 of each is stage 11's linear run and stage 12's run (import the
# bundles nav-learning-keep and nav-learning-bounded-mean first: only four runs train).
# Rule, stated before the new seeds run: policy.mean_bound 1.0 becomes nav.train's
# default if its mean validation SR over the three seeds is not lower and its mean CR is
# lower than unbounded's; otherwise the unbounded mean stays.
#   relnav table nav-learning-bounded-mean-seeds --rows policy.mean_bound --metric sr_pct,cr_pct,tr_pct,selected_env_steps,selected_val_sr_pct
#   relnav plot --bundle DIR --over-seeds --metric val_sr_pct,val_cr_pct,sigma,speed_mps
name: nav-learning-bounded-mean-seeds
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  ppo: { lr: 1.0e-4, time_limit: bootstrap, lr_schedule: linear }
  warm_start: { teacher: dsoa, demo_env_steps: 8000, dagger_rounds: 2, epochs: 16 }
  policy:
    entity_hidden: 64
    attention_width: 64
    attention_heads: 8
    entity_width: 64
    robot_width: 64
    robot_attention_width: 64
    gru_hidden: 128
    head_width: 64
    head_layers: 2
    log_std_init: 0.0
    entity_features: clearance
  train: { total_env_steps: 2000000, eval_episodes: 200, eval_cases: val, select: { every: 400, episodes: 100 } }
grid:
  policy.mean_bound: [null, 1.0]
seeds: [0, 1, 2]
requires: { cpus: 2 }
table: { rows: [policy.mean_bound], metrics: [sr_pct, cr_pct, tr_pct, mean_return, selected_env_steps, selected_val_sr_pct, gi_pct, itr_pct] }
