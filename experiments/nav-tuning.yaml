# Settings of the rule-based navigation baselines (paper Table VI, rows ORCA and DSOA),
# chosen on 500 validation cases (`cases: val`, stream CaseSplit::NavVal), which never
# share a case with the 500 test cases that BENCHMARKS.md reports. Rule: the highest SR,
# ties broken by the lower CR. Rerun with
#   relnav submit experiments/nav-tuning.yaml && relnav table SWEEP
# The chosen values are the defaults of DsoaConfig and NavEvalConfig.orca (policy.rs, eval.rs).
name: dsoa-tuning
kind: nav.eval
base: { policy: dsoa, cases: val, episodes: 500 }
grid:
  dsoa.margin: [0.1, 0.2, 0.3, 0.4, 0.5]
  dsoa.combination: [product, weighted]
seeds: [0]
table:
  rows: [dsoa.combination, dsoa.margin]
  metrics: [sr_pct, cr_pct, tr_pct, itr_pct, gi_pct]
---
# The robot's ORCA: the safety space added to its radius and its time horizon for
# humans (CrowdNav++'s 0.15 m and 5 s are the humans' own settings).
name: orca-robot-tuning
kind: nav.eval
base: { policy: orca, cases: val, episodes: 500 }
grid:
  orca.safety_space: [0.0, 0.15, 0.3]
  orca.time_horizon: [2.0, 5.0]
seeds: [0]
table:
  rows: [orca.safety_space, orca.time_horizon]
  metrics: [sr_pct, cr_pct, tr_pct, itr_pct, gi_pct]
