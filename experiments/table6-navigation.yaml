# Table VI (navigation in the group crowd), one sweep per row, 3 seeds each; every
# nav.train run ends with the 500 test episodes (mean actions) and reports nav.eval's
# metrics. The whole table, stacked by sweep, in the paper's column order:
#   relnav table S1 S2 ... S10 --metric sr_pct,cr_pct,tr_pct,nt_s,pl_m,itr_pct,sd_m,gi_pct
# Before submitting, train the two forecasters of experiments/nav-forecasters.yaml (or
# import experiments/results/nav-forecasters, which carries their checkpoints, so every
# coordinator's rows read the same two) and name them: relnav alias set nav-full RUN
# (model.group dynamic), relnav alias set nav-pairwise RUN (model.group none); the rows
# that read them are refused until then.
# Rewards: the paper's rows use the paper's forms of r_pred_h and r_dist_o (`form:
# distance`) and its r_goal as the "potential-based" reward it names: the difference of
# the potential -alpha ||x - g|| (the default form; the literal per-step -alpha d pays
# 200x less per metre of progress and ranks standing still near a collision). r_group is
# the default penalty form (never positive; the paper's signed form pays for waiting
# outside the hulls). The CrowdNav++ row keeps CrowdNav++'s reward (the default reward
# without r_group).
# Learner: every RL row is nav.train at its defaults (revision 3, README "PPO
# conventions": a DAgger warm start from DSOA, PPO at lr 1e-4 with timeouts bootstrapped,
# the best validated policy kept, 2e6 env steps); rows differ only in their forecasts and
# rewards, as in the paper's comparison. CrowdNav++'s own learner (2e7 env steps from a
# random network at lr 4e-5) is not rerun here. About 18 min per run on two idle cores
# with constant-velocity, no or oracle forecasts (20-23 min with a predict.train worker
# beside), about 3.3x that with a learned forecaster (76 min: BENCHMARKS "Table VI through
# the coordinator", Time), so about 17 hours of two cores for the 24 trained
# runs; the sweeps' runs resume from checkpoints, and bundles carry them between
# machines (experiments/results/README.md).
# The paper's claims checked on this table, and the rule for each verdict, were written
# in BENCHMARKS.md ("Table VI through the coordinator") before its learned rows ran.
#
# ORCA: the robot runs ORCA toward its goal (nav.eval on the same 500 test cases).
name: table6-orca
kind: nav.eval
base: { policy: orca, episodes: 500 }
seeds: [0, 1, 2]
table: { rows: [policy], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# DSOA: dynamical-system modulation around the humans and obstacles.
name: table6-dsoa
kind: nav.eval
base: { policy: dsoa, episodes: 500 }
seeds: [0, 1, 2]
table: { rows: [policy], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# RL (no prediction): the same network and PPO, forecasts = current positions, no
# prediction reward, no group reward.
name: table6-rl-no-prediction
kind: nav.train
base:
  forecast: { kind: none }
  env:
    reward:
      use_group: false
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# RL (constant velocity): forecasts extrapolate each human's last step; no group reward.
name: table6-rl-constant-velocity
kind: nav.train
base:
  forecast: { kind: constant_velocity }
  env:
    reward:
      use_group: false
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# Group-Aware: SocialGroupNav's term read as our PPO network with history only (no
# prediction) and a constant 0.15 penalty per step inside a group's hull of 10 points
# per member circle (RL.md); its own learners were value-based.
name: table6-group-aware
kind: nav.train
base:
  forecast: { kind: none }
  env:
    reward:
      use_group: false
      group_inside_penalty: 0.15
      group_hull: { shape: member_discs, samples: 10 }
      group_visible_only: false
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# CrowdNav++: its reward (the defaults) and a learned forecaster; a pairwise-only
# relational predictor stands in for its GST (which is not reimplemented here).
name: table6-crowdnav-plus-plus
kind: nav.train
base:
  forecast: { kind: learned, checkpoint: { alias: nav-pairwise, artifact: checkpoint.best.bpk } }
  env: { reward: { use_group: false } }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# Ours w/o DHG + GR: the pairwise relational predictor, the paper's reward without r_group.
name: table6-ours-without-dhg-gr
kind: nav.train
base:
  forecast: { kind: learned, checkpoint: { alias: nav-pairwise, artifact: checkpoint.best.bpk } }
  env:
    reward:
      use_group: false
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# Ours w/o GR: the full predictor (DCG + DHG), the paper's reward without r_group.
name: table6-ours-without-gr
kind: nav.train
base:
  forecast: { kind: learned, checkpoint: { alias: nav-full, artifact: checkpoint.best.bpk } }
  env:
    reward:
      use_group: false
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# Ours: the full predictor and the group reward r_group on the members' hulls.
name: table6-ours
kind: nav.train
base:
  forecast: { kind: learned, checkpoint: { alias: nav-full, artifact: checkpoint.best.bpk } }
  env:
    reward:
      use_group: true
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
---
# Oracle: the true future positions in place of forecasts, with the group reward.
name: table6-oracle
kind: nav.train
base:
  forecast: { kind: oracle }
  env:
    reward:
      use_group: true
      prediction: { form: distance }
      obstacle_distance: { form: distance }
seeds: [0, 1, 2]
table: { rows: [forecast.kind], metrics: [sr_pct, cr_pct, tr_pct, nt_s, pl_m, itr_pct, sd_m, gi_pct] }
