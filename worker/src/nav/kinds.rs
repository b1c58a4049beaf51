//! The navigation job kinds: `nav.train` (Section V's recurrent PPO with checkpoints,
//! resume and a final evaluation) and `nav.eval` (Table VI's metrics for any policy).
//!
//! `nav.train` writes `checkpoint.last.bpk` (network, Adam, progress) every
//! `train.checkpoint_every` updates, when cancelled and at the end; a run leased again
//! after its worker was lost resumes from it, and one resumed from a segment boundary
//! continues exactly as the uninterrupted run (see [`super::train`]). A stopping
//! worker's run (SIGTERM, a batch scheduler's limit) writes no checkpoint of its own, so
//! its next attempt resumes from a boundary and the seed's result does not depend on
//! when the worker was stopped; only a cancelled run keeps its state mid-segment. At the
//! end it stores `policy.final.bpk` (no optimizer state) and scores the policy with mean
//! actions on `train.eval_episodes` test cases, reporting the same metrics as `nav.eval`.
//! With `train.select`, the policy is validated every `select.every` updates, the best
//! one kept as `policy.best.bpk`, and that one is the final policy ([`super::selection`]).

use burn::module::Module;
use serde_json::json;

use super::config::{NavTrainConfig, Selection};
use super::learned_forecast;
use super::navigator;
use super::network::PolicyNet;
use super::selection;
use super::train::{TrainError, Trainer, UpdateReport};
use crate::job::{
    ArtifactInput, ArtifactRef, ConfigError, JobContext, JobError, JobKind, JobOutput, Phase, Requires, StopReason,
};
use crate::sim::eval::{NavEvalConfig, evaluate};
use crate::sim::forecast::ForecastSource;
use crate::sim::policy::PolicyName;
use crate::sim::render::render_artifacts;
use crate::sim::reward::RewardTerms;
use crate::tensor::checkpoint;

/// The resumable checkpoint of a `nav.train` run.
pub const LAST_CHECKPOINT: &str = "checkpoint.last.bpk";
/// The trained policy, what `nav.eval` with `policy: rl` reads: the best validated one
/// when `train.select` is set, else the last update's.
pub const FINAL_POLICY: &str = "policy.final.bpk";
/// The best validated policy so far, when `train.select` is set.
pub const BEST_POLICY: &str = "policy.best.bpk";

/// `nav.train`: trains the navigator with recurrent PPO.
pub struct NavTrainKind;

/// `nav.eval`: evaluates a robot policy on seeded test (or validation) cases.
pub struct NavEvalKind;

impl From<TrainError> for JobError {
    fn from(err: TrainError) -> Self {
        match err {
            TrainError::Config(_) | TrainError::Checkpoint(_) | TrainError::Resume(_) | TrainError::Features(_) => {
                JobError::Input(err.to_string())
            }
            _ => JobError::Failed(err.to_string()),
        }
    }
}

impl JobKind for NavTrainKind {
    const NAME: &'static str = "nav.train";
    // 2: r_group's default form became a penalty, the default network compact.
    // 3: the learner's defaults became the screen's (README "PPO conventions"): lr 1e-4,
    // timeouts bootstrapped, clearances in the entity rows, a DAgger warm start from DSOA,
    // the best validated policy kept, 2e6 env steps.
    const REVISION: u32 = 3;
    const DESCRIPTION: &'static str = "train the attention navigator with recurrent PPO (forecast none | constant_velocity | oracle), then evaluate it";
    type Config = NavTrainConfig;

    fn validate(config: &NavTrainConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn requires(_config: &NavTrainConfig) -> Requires {
        Requires { cpus: 2 }
    }

    fn inputs(config: &NavTrainConfig) -> Vec<ArtifactInput> {
        forecast_input(&config.forecast).into_iter().collect()
    }

    fn run(config: NavTrainConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let (mut trainer, resumed_after) = start(&config, ctx)?;
        let total = config.updates();
        ctx.begin_phase(Phase::Train);
        ctx.set_progress(trainer.updates(), total);
        while trainer.updates() < total {
            if let Err(cancelled) = ctx.check_cancelled() {
                // A stopping worker's run is resumed elsewhere: from the last periodic
                // checkpoint (a segment boundary) it continues exactly as if uninterrupted,
                // for at most one checkpoint interval's work. Best effort: a lost lease
                // refuses the write, and the last periodic one stands.
                if ctx.stop_reason() != Some(StopReason::WorkerStopping) {
                    let _ = ctx.put_artifact(LAST_CHECKPOINT, &trainer.checkpoint(true)?);
                }
                return Err(cancelled);
            }
            let report = trainer.iterate(ctx.pool())?;
            if report.update.is_multiple_of(config.train.log_every) || report.update == total {
                log_update(ctx, &report);
            }
            if let Some(select) = config.train.select.as_ref().filter(|select| select.due(report.update, total)) {
                // Before the checkpoint, so that the checkpoint knows the best score so far.
                validate(&config, select, &mut trainer, &report, ctx)?;
            }
            ctx.set_progress(report.update, total);
            if report.update.is_multiple_of(config.train.checkpoint_every) {
                ctx.put_artifact(LAST_CHECKPOINT, &trainer.checkpoint(true)?)?;
            }
        }
        ctx.put_artifact(LAST_CHECKPOINT, &trainer.checkpoint(true)?)?;
        let final_policy = final_policy(&trainer, ctx)?;
        ctx.put_artifact(FINAL_POLICY, &final_policy)?;
        finish(&config, &trainer, &final_policy, resumed_after, ctx)
    }
}

/// Scores the policy after `report`'s update on the selection's validation cases, logs
/// the score, and stores the policy as `policy.best.bpk` when it is the best so far.
fn validate(
    config: &NavTrainConfig,
    select: &Selection,
    trainer: &mut Trainer,
    report: &UpdateReport,
    ctx: &JobContext,
) -> Result<(), JobError> {
    let at = selection::At { update: report.update, env_steps: report.env_steps };
    let score = selection::score(config, select, trainer.net().valid(), trainer.forecaster(), at, ctx)?;
    let points = [
        ("val_sr_pct", score.sr_pct),
        ("val_cr_pct", score.cr_pct),
        ("val_tr_pct", score.tr_pct),
        ("val_return", score.mean_return),
    ];
    for (name, value) in points {
        ctx.metric(report.env_steps, name, value);
    }
    if trainer.offer_selection(score) {
        ctx.put_artifact(BEST_POLICY, &trainer.checkpoint(false)?)?;
    }
    Ok(())
}

/// The final policy's bytes: the best validated one when the run selected, else the last.
fn final_policy(trainer: &Trainer, ctx: &JobContext) -> Result<Vec<u8>, JobError> {
    if trainer.progress().selected.is_some()
        && let Some(best) = ctx.get_artifact(BEST_POLICY)?
    {
        return Ok(best);
    }
    Ok(trainer.checkpoint(false)?)
}

/// A fresh trainer, or one resumed from the run's stored checkpoint (and after how many updates).
fn start(config: &NavTrainConfig, ctx: &JobContext) -> Result<(Trainer, Option<u64>), JobError> {
    let forecaster = learned_forecast::forecaster(&config.forecast, &config.env, ctx)?;
    let Some(bytes) = ctx.get_artifact(LAST_CHECKPOINT)? else {
        if config.warm_start.is_some() {
            ctx.begin_phase(Phase::WarmStart);
        }
        let mut on_warm_start = |done, total| ctx.set_progress(done, total);
        let trainer = Trainer::new_watched(config.clone(), ctx.seed(), forecaster, ctx.pool(), &mut on_warm_start)?;
        return Ok((trainer, None));
    };
    let device = crate::tensor::device::training_device();
    let restored = checkpoint::decode::<PolicyNet>(&bytes, &device).map_err(TrainError::from)?;
    let done = restored.header.progress.updates;
    Ok((Trainer::resume(config.clone(), ctx.seed(), restored, device, forecaster)?, Some(done)))
}

/// One update's figures as metric points at its env step count (NaN rates, before the
/// first finished episode, are left out).
fn log_update(ctx: &JobContext, report: &UpdateReport) {
    let stats = &report.stats;
    let points = [
        ("train_return", report.mean_return),
        ("train_sr_pct", 100.0 * report.success_rate),
        ("train_cr_pct", 100.0 * report.collision_rate),
        ("train_tr_pct", 100.0 * report.timeout_rate),
        ("policy_loss", stats.policy_loss),
        ("value_loss", stats.value_loss),
        ("entropy", stats.entropy),
        ("approx_kl", stats.approx_kl),
        ("clip_fraction", stats.clip_fraction),
        ("explained_variance", stats.explained_variance),
        ("grad_norm", stats.grad_norm),
        ("lr", report.lr),
        ("env_steps_per_s", report.steps_per_second),
        ("sigma", report.sigma),
        ("action_norm", report.mean_action_norm),
        ("speed_mps", report.mean_speed),
    ];
    for (name, value) in points {
        if value.is_finite() {
            ctx.metric(report.env_steps, name, value);
        }
    }
    for (term, mean) in report.reward_terms.iter().flat_map(RewardTerms::reported) {
        ctx.metric(report.env_steps, &format!("train_reward_{term}"), mean);
    }
}

/// The final evaluation and the run's figures.
fn finish(
    config: &NavTrainConfig,
    trainer: &Trainer,
    final_policy: &[u8],
    resumed_after: Option<u64>,
    ctx: &JobContext,
) -> Result<JobOutput, JobError> {
    let mut output = match config.train.eval_episodes {
        0 => JobOutput::default(),
        episodes => {
            let eval = final_eval_config(config, episodes);
            let device = crate::tensor::device::training_device();
            let net = checkpoint::decode::<PolicyNet>(final_policy, &device).map_err(TrainError::from)?.model;
            let navigator = navigator::learned(net.valid(), &eval.env, trainer.forecaster())?;
            evaluate(&eval, &navigator, ctx)?
        }
    };
    let progress = trainer.progress();
    let metrics = &mut output.metrics;
    if let Some(selected) = progress.selected {
        metrics.insert("selected_update".into(), selected.update as f64);
        metrics.insert("selected_env_steps".into(), selected.env_steps as f64);
        metrics.insert("selected_val_sr_pct".into(), selected.sr_pct);
        metrics.insert("selected_val_cr_pct".into(), selected.cr_pct);
        metrics.insert("selected_val_tr_pct".into(), selected.tr_pct);
    }
    metrics.insert("train_updates".into(), progress.updates as f64);
    metrics.insert("train_env_steps".into(), progress.env_steps as f64);
    metrics.insert("train_episodes".into(), progress.episodes as f64);
    metrics.insert("train_seconds".into(), progress.train_seconds);
    if let Some(warm) = progress.warm_start {
        metrics.insert("warm_start_env_steps".into(), warm.demo_env_steps as f64);
        metrics.insert("warm_start_teacher_sr_pct".into(), warm.teacher_sr_pct);
        if let Some(student) = warm.student_sr_pct {
            metrics.insert("warm_start_student_sr_pct".into(), student);
        }
        metrics.insert("warm_start_first_action_mse".into(), warm.first_action_mse);
        metrics.insert("warm_start_last_action_mse".into(), warm.last_action_mse);
        metrics.insert("warm_start_last_value_mse".into(), warm.last_value_mse);
    }
    let eval_details = std::mem::take(&mut output.details);
    output.details = json!({
        "resumed_after_updates": resumed_after,
        "artifacts": match progress.selected {
            Some(_) => vec![LAST_CHECKPOINT, FINAL_POLICY, BEST_POLICY],
            None => vec![LAST_CHECKPOINT, FINAL_POLICY],
        },
        "eval": eval_details,
    });
    Ok(output)
}

/// A learned forecaster's checkpoint, a `predict.train` run's.
fn forecast_input(source: &ForecastSource) -> Option<ArtifactInput> {
    match source {
        ForecastSource::Learned { checkpoint } => Some(ArtifactInput {
            field: "forecast.checkpoint".into(),
            reference: checkpoint.clone(),
            kinds: &[crate::predict::kinds::PredictTrainKind::NAME],
        }),
        _ => None,
    }
}

/// `nav.eval`'s config for the final evaluation: the training env and forecast, the test cases.
fn final_eval_config(config: &NavTrainConfig, episodes: u64) -> NavEvalConfig {
    NavEvalConfig {
        policy: PolicyName::Rl,
        episodes,
        cases: config.train.eval_cases,
        env: config.env.clone(),
        forecast: config.forecast.clone(),
        ..NavEvalConfig::default()
    }
}

impl JobKind for NavEvalKind {
    const NAME: &'static str = "nav.eval";
    // 2: r_group's default form became a penalty (mean_return changes).
    const REVISION: u32 = 2;
    const DESCRIPTION: &'static str = "evaluate a robot policy (orca | dsoa | rl with a nav.train checkpoint) on seeded test cases: SR CR TR NT PL ITR SD GI";
    type Config = NavEvalConfig;

    fn validate(config: &NavEvalConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn inputs(config: &NavEvalConfig) -> Vec<ArtifactInput> {
        let input = |reference: &ArtifactRef| ArtifactInput {
            field: "checkpoint".into(),
            reference: reference.clone(),
            kinds: &[NavTrainKind::NAME],
        };
        config.checkpoint.iter().map(input).chain(forecast_input(&config.forecast)).collect()
    }

    fn run(config: NavEvalConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let navigator = navigator::for_eval(&config, ctx)?;
        let output = evaluate(&config, &navigator, ctx)?;
        for (name, bytes) in render_artifacts(&config, &navigator, ctx.seed())? {
            ctx.put_artifact(&name, &bytes)?;
        }
        Ok(output)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use burn::module::{ModuleVisitor, Param};
    use burn::tensor::{Device, Tensor};
    use serde_json::Value;

    use super::*;
    use std::sync::OnceLock;

    use crate::job::{ArtifactStore, CancelFlag, MemoryArtifacts, MemoryMetrics, MetricSink, Progress, Registry};
    use crate::nav::train::tests::tiny_policy;

    /// A tiny nav.train config: `updates` updates of 4 envs x 8 steps, checkpoints every 2.
    fn tiny(updates: u64) -> Value {
        json!({
            "policy": tiny_policy(),
            "ppo": { "n_envs": 4, "n_steps": 8, "epochs": 1, "lr_schedule": "constant" },
            "train": { "total_env_steps": updates * 32, "checkpoint_every": 2, "eval_episodes": 3, "select": null },
            "warm_start": null,
        })
    }

    fn context(artifacts: &Arc<MemoryArtifacts>, metrics: &Arc<MemoryMetrics>) -> JobContext {
        JobContext::local_with_stores(4, 2, metrics.clone(), artifacts.clone())
    }

    fn run(config: &Value, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let registry = Registry::standard();
        let kind = registry.get("nav.train").expect("registered");
        let prepared = kind.prepare(config).expect("valid config");
        kind.run(&prepared.canonical, ctx)
    }

    /// Every parameter value of a checkpoint's network, in module order (records also hold
    /// random parameter ids, so their bytes differ between equal networks).
    fn parameters(bytes: &[u8]) -> Vec<f32> {
        struct Collect(Vec<f32>);
        impl ModuleVisitor for Collect {
            fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
                self.0.extend(crate::tensor::to_host(param.val()));
            }
        }
        let restored = checkpoint::decode::<PolicyNet>(bytes, &Device::flex()).expect("decodes");
        let mut collect = Collect(Vec::new());
        restored.model.visit(&mut collect);
        collect.0
    }

    /// A store holding the checkpoint of a run cancelled before its first update, so that
    /// runs compared below start from the same network whatever other tests draw from
    /// burn's global RNG meanwhile.
    fn started_store(initial: &[u8]) -> Arc<MemoryArtifacts> {
        let store = Arc::new(MemoryArtifacts::default());
        store.put(LAST_CHECKPOINT, initial).expect("store");
        store
    }

    #[test]
    fn train_logs_checkpoints_evaluates_and_a_resumed_run_matches_the_uninterrupted_one() {
        let (fresh, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        let ctx = context(&fresh, &metrics);
        ctx.cancel_flag().cancel();
        assert!(matches!(run(&tiny(4), &ctx), Err(JobError::Cancelled)));
        let initial = fresh.get(LAST_CHECKPOINT).expect("store").expect("checkpoint on cancel");

        let (artifacts, metrics) = (started_store(&initial), Arc::new(MemoryMetrics::default()));
        let whole = run(&tiny(4), &context(&artifacts, &metrics)).expect("trains");
        for name in ["sr_pct", "cr_pct", "tr_pct", "gi_pct", "train_updates", "train_env_steps", "train_seconds"] {
            assert!(whole.metrics.contains_key(name), "{name} missing: {:?}", whole.metrics);
        }
        assert_eq!(whole.metrics["train_updates"], 4.0);
        assert_eq!(whole.metrics["train_env_steps"], 128.0);
        assert_eq!(whole.metrics["episodes"], 3.0);
        let logged: Vec<(u64, String, f64)> = metrics.points();
        let steps: Vec<u64> = logged.iter().filter(|p| p.1 == "policy_loss").map(|p| p.0).collect();
        assert_eq!(steps, vec![32, 64, 96, 128], "one point per update at its env step count");
        assert!(logged.iter().any(|p| p.1 == "explained_variance") && logged.iter().any(|p| p.1 == "env_steps_per_s"));
        let final_policy = artifacts.get(FINAL_POLICY).expect("store").expect("final policy stored");
        assert!(checkpoint::decode::<PolicyNet>(&final_policy, &Device::flex()).expect("decodes").optimizer.is_none());

        // Stopped after 2 updates (a segment boundary), then leased again with the full budget.
        let (resumed, resumed_metrics) = (started_store(&initial), Arc::new(MemoryMetrics::default()));
        run(&tiny(2), &context(&resumed, &resumed_metrics)).expect("first half");
        let second = run(&tiny(4), &context(&resumed, &resumed_metrics)).expect("resumes");
        assert_eq!(second.details["resumed_after_updates"], 2);
        let resumed_policy = resumed.get(FINAL_POLICY).expect("store").expect("stored");
        let (resumed, whole_run) = (parameters(&resumed_policy), parameters(&final_policy));
        assert!(!whole_run.is_empty() && whole_run != parameters(&initial), "training changed nothing");
        assert!(resumed == whole_run, "resumed training diverged from the uninterrupted run");
        for name in ["sr_pct", "cr_pct", "tr_pct", "mean_return", "pl_m"] {
            assert_eq!(second.metrics.get(name), whole.metrics.get(name), "{name}");
        }
    }

    /// Validated every 2 updates, the run's final policy is the best validated one (its
    /// score the highest of the logged ones, the earliest of equals), stored as
    /// `policy.best.bpk` too; a run resumed at a boundary selects the same policy.
    #[test]
    fn a_selecting_run_keeps_its_best_validated_policy_and_resumes_to_the_same_choice() {
        let selecting = |updates: u64| {
            let mut config = tiny(updates);
            config["train"]["select"] = json!({ "every": 2, "episodes": 3 });
            config
        };
        let fresh = Arc::new(MemoryArtifacts::default());
        let ctx = context(&fresh, &Arc::new(MemoryMetrics::default()));
        ctx.cancel_flag().cancel();
        assert!(matches!(run(&selecting(6), &ctx), Err(JobError::Cancelled)));
        let initial = fresh.get(LAST_CHECKPOINT).expect("store").expect("checkpoint on cancel");

        let (artifacts, metrics) = (started_store(&initial), Arc::new(MemoryMetrics::default()));
        let whole = run(&selecting(6), &context(&artifacts, &metrics)).expect("trains");
        let logged = metrics.points();
        let series =
            |name: &str| -> Vec<(u64, f64)> { logged.iter().filter(|p| p.1 == name).map(|p| (p.0, p.2)).collect() };
        let (sr, cr, ret) = (series("val_sr_pct"), series("val_cr_pct"), series("val_return"));
        assert_eq!(sr.iter().map(|p| p.0).collect::<Vec<_>>(), [64, 128, 192], "validated every 2 updates");
        let key = |i: usize| (sr[i].1, -cr[i].1, ret[i].1);
        let best = (0..sr.len()).fold(0, |best, i| if key(i) > key(best) { i } else { best });
        assert_eq!(whole.metrics["selected_env_steps"], sr[best].0 as f64, "{sr:?} {cr:?} {ret:?}");
        assert_eq!(whole.metrics["selected_update"], 2.0 * (best + 1) as f64);
        assert_eq!(whole.metrics["selected_val_sr_pct"], sr[best].1);
        let final_policy = artifacts.get(FINAL_POLICY).expect("store").expect("final policy");
        assert_eq!(artifacts.get(BEST_POLICY).expect("store").as_deref(), Some(final_policy.as_slice()));

        let (resumed, resumed_metrics) = (started_store(&initial), Arc::new(MemoryMetrics::default()));
        run(&selecting(2), &context(&resumed, &resumed_metrics)).expect("first third");
        let second = run(&selecting(6), &context(&resumed, &resumed_metrics)).expect("resumes");
        assert_eq!(second.details["resumed_after_updates"], 2);
        assert_eq!(second.metrics["selected_update"], whole.metrics["selected_update"]);
        let resumed_policy = resumed.get(FINAL_POLICY).expect("store").expect("stored");
        assert!(parameters(&resumed_policy) == parameters(&final_policy), "the resumed run chose another policy");
        for name in ["sr_pct", "cr_pct", "tr_pct", "mean_return"] {
            assert_eq!(second.metrics.get(name), whole.metrics.get(name), "{name}");
        }
    }

    /// A metric sink that only stops the run (by `stop`) at its first point of env step `step`.
    struct StopAt {
        step: u64,
        stop: fn(&CancelFlag),
        flag: OnceLock<CancelFlag>,
    }

    impl MetricSink for StopAt {
        fn record(&self, step: u64, _name: &str, _value: f64) {
            if let (true, Some(flag)) = (step == self.step, self.flag.get()) {
                (self.stop)(flag);
            }
        }
    }

    #[test]
    fn a_stopping_workers_run_resumes_from_a_boundary_as_if_uninterrupted_and_a_cancelled_one_mid_segment() {
        let fresh = Arc::new(MemoryArtifacts::default());
        let ctx = context(&fresh, &Arc::new(MemoryMetrics::default()));
        ctx.cancel_flag().cancel();
        assert!(matches!(run(&tiny(4), &ctx), Err(JobError::Cancelled)));
        let initial = fresh.get(LAST_CHECKPOINT).expect("store").expect("checkpoint on cancel");
        let whole_store = started_store(&initial);
        let whole = run(&tiny(4), &context(&whole_store, &Arc::new(MemoryMetrics::default()))).expect("trains");
        let whole_policy = parameters(&whole_store.get(FINAL_POLICY).expect("store").expect("stored"));

        // Stopped after update 3 of 4, checkpoints every 2: a stopping worker leaves the
        // boundary's checkpoint (update 2), a cancel stores update 3's.
        for (stop, resumed_after) in [(CancelFlag::stop_worker as fn(&CancelFlag), 2), (CancelFlag::cancel, 3)] {
            let store = started_store(&initial);
            let sink = Arc::new(StopAt { step: 3 * 32, stop, flag: OnceLock::new() });
            let ctx = JobContext::local_with_stores(4, 2, sink.clone(), store.clone());
            sink.flag.set(ctx.cancel_flag().clone()).expect("set once");
            assert!(matches!(run(&tiny(4), &ctx), Err(JobError::Cancelled)));
            let second = run(&tiny(4), &context(&store, &Arc::new(MemoryMetrics::default()))).expect("resumes");
            assert_eq!(second.details["resumed_after_updates"], resumed_after);
            if resumed_after == 2 {
                let policy = parameters(&store.get(FINAL_POLICY).expect("store").expect("stored"));
                assert!(policy == whole_policy, "the stopped run diverged from the uninterrupted one");
                for name in ["sr_pct", "cr_pct", "tr_pct", "mean_return", "pl_m"] {
                    assert_eq!(second.metrics.get(name), whole.metrics.get(name), "{name}");
                }
            }
        }
    }

    /// What a coordinator shows of a run only moves forward: warm-start, train, then
    /// the final evaluation's cases, each phase ending with all of it done.
    #[test]
    fn a_runs_phase_and_progress_only_move_forward() {
        let seen = Arc::new(std::sync::Mutex::new(Vec::new()));
        let record = seen.clone();
        let progress = Progress::watched(Box::new(move |phase, fraction| {
            record.lock().expect("not poisoned").push((phase, fraction));
        }));
        let mut config = tiny(4);
        config["warm_start"] = json!({ "demo_env_steps": 256, "epochs": 1 });
        let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        run(&config, &context(&artifacts, &metrics).with_progress(progress)).expect("trains");
        let seen = seen.lock().expect("not poisoned").clone();
        assert!(seen.windows(2).all(|pair| pair[0] <= pair[1]), "phase, then fraction, never go back: {seen:?}");
        let phases: Vec<Option<Phase>> = seen.iter().map(|(phase, _)| *phase).collect();
        assert_eq!(phases.first(), Some(&Some(Phase::WarmStart)), "{seen:?}");
        for phase in [Phase::Train, Phase::Test] {
            let last =
                seen.iter().rev().find(|(p, _)| *p == Some(phase)).unwrap_or_else(|| panic!("{phase:?}: {seen:?}"));
            assert_eq!(last.1, 1.0, "{phase:?} ends with all of it done");
        }
    }

    #[test]
    fn a_cancelled_run_stores_its_checkpoint_and_another_config_cannot_resume_it() {
        let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        let ctx = context(&artifacts, &metrics);
        ctx.cancel_flag().cancel();
        assert!(matches!(run(&tiny(4), &ctx), Err(JobError::Cancelled)));
        let stored = artifacts.get(LAST_CHECKPOINT).expect("store").expect("checkpoint on cancel");
        let header = checkpoint::decode::<PolicyNet>(&stored, &Device::flex()).expect("decodes").header;
        assert_eq!(header.progress.updates, 0);
        let mut other = tiny(4);
        other["ppo"]["lr"] = json!(1e-3);
        let err = run(&other, &context(&artifacts, &metrics)).expect_err("another ppo config");
        assert!(matches!(&err, JobError::Input(message) if message.contains("cannot resume")), "{err}");
    }

    /// A saved policy scored by `nav.eval` gives what its training's final evaluation gave,
    /// whichever entity features it reads (the navigator builds them from the network's
    /// config).
    #[test]
    fn nav_eval_of_the_final_policy_reproduces_the_final_evaluation() {
        for features in ["offsets", "clearance"] {
            let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
            let mut config = tiny(2);
            config["policy"]["entity_features"] = json!(features);
            let trained = run(&config, &context(&artifacts, &metrics)).expect("trains");
            let dir = tempfile::tempdir().expect("tempdir");
            let path = dir.path().join(FINAL_POLICY);
            std::fs::write(&path, artifacts.get(FINAL_POLICY).expect("store").expect("stored")).expect("writes");
            let registry = Registry::standard();
            let eval = registry.get("nav.eval").expect("registered");
            let prepared = eval.prepare(&json!({ "policy": "rl", "checkpoint": path, "episodes": 3 })).expect("valid");
            let scored = eval.run(&prepared.canonical, &context(&artifacts, &metrics)).expect("evaluates");
            for name in ["sr_pct", "cr_pct", "tr_pct", "mean_return", "pl_m", "itr_pct"] {
                assert_eq!(scored.metrics.get(name), trained.metrics.get(name), "{features}: {name}");
            }
            if features == "offsets" {
                let config = json!({ "policy": "rl", "checkpoint": path, "forecast": { "kind": "oracle" } });
                let prepared = eval.prepare(&config).expect("valid");
                let err =
                    eval.run(&prepared.canonical, &JobContext::local(0)).expect_err("trained with constant velocity");
                assert!(err.to_string().contains("forecast"), "{err}");
            }
        }
    }

    /// `render` stores the asked episodes as pictures, each a PNG of the episode it names
    /// (a different episode draws a different picture); an episode past `episodes` is refused.
    #[test]
    fn nav_eval_draws_the_episodes_render_names() {
        let registry = Registry::standard();
        let eval = registry.get("nav.eval").expect("registered");
        let config = json!({ "policy": "orca", "episodes": 2, "render": { "episodes": [0, 1], "pixels": 96 } });
        let prepared = eval.prepare(&config).expect("valid");
        let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        eval.run(&prepared.canonical, &context(&artifacts, &metrics)).expect("evaluates");
        let picture = |name: &str| artifacts.get(name).expect("store").unwrap_or_else(|| panic!("{name} stored"));
        let (first, second) = (picture("episode-0.png"), picture("episode-1.png"));
        for png in [&first, &second] {
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
            let height = u32::from_be_bytes(png[20..24].try_into().expect("IHDR height"));
            assert_eq!(height, 96);
        }
        assert_ne!(first, second);
        assert!(artifacts.get("episode-0.gif").expect("store").is_none(), "no GIF unless asked");
        let past = json!({ "episodes": 2, "render": { "episodes": [2] } });
        let err = eval.prepare(&past).expect_err("episode 2 of 2");
        assert_eq!(err.field.as_deref(), Some("render.episodes"), "{err}");
        let plain = eval.prepare(&json!({ "episodes": 2 })).expect("valid");
        assert!(plain.canonical.get("render").is_none(), "configs without pictures keep their hash");
    }

    /// nav.train with the trained (here: untrained) relational predictor read from a file,
    /// the row "Ours" is made of; the final evaluation runs with it too.
    #[test]
    fn nav_train_runs_with_a_learned_forecaster() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("predictor.bpk");
        let bytes = crate::predict::serving::untrained_checkpoint(crate::predict::config::Preset::Full, 5, 5);
        std::fs::write(&path, bytes.expect("encodes")).expect("writes");
        let mut config = tiny(1);
        config["forecast"] = json!({ "kind": "learned", "checkpoint": path });
        let (artifacts, metrics) = (Arc::new(MemoryArtifacts::default()), Arc::new(MemoryMetrics::default()));
        let output = run(&config, &context(&artifacts, &metrics)).expect("trains");
        assert_eq!(output.metrics["train_updates"], 1.0);
        assert_eq!(output.metrics["episodes"], 3.0);
        let mut wrong = tiny(1);
        wrong["forecast"] = json!({ "kind": "learned", "checkpoint": dir.path().join("missing.bpk") });
        assert!(matches!(run(&wrong, &context(&artifacts, &metrics)), Err(JobError::Input(_))));
    }

    #[test]
    fn bad_configs_are_refused_naming_the_field() {
        let registry = Registry::standard();
        let train = registry.get("nav.train").expect("registered");
        let cases = [
            (json!({ "ppo": { "minibatches": 3 } }), "ppo.minibatches"),
            (json!({ "ppo": { "n_steps": 0 } }), "ppo.n_steps"),
            (json!({ "train": { "total_env_steps": 0 } }), "train.total_env_steps"),
            (json!({ "train": { "checkpoint_every": 0 } }), "train.checkpoint_every"),
            (json!({ "env": { "predict_steps": 4 } }), "env.predict_steps"),
            (json!({ "forecast": { "kind": "oracle" }, "env": { "world": { "robot_visible": true } } }), "forecast"),
            (json!({ "forecast": { "kind": "gst" } }), "forecast"),
            (json!({ "policy": { "attention_heads": 3 } }), "policy"),
        ];
        for (config, field) in cases {
            let err = train.prepare(&config).expect_err(field);
            assert!(err.field.as_deref().is_some_and(|f| f.starts_with(field)), "{config}: {err:?}");
        }
        let eval = registry.get("nav.eval").expect("registered");
        for (config, field) in [
            (json!({ "policy": "rl" }), "checkpoint"),
            (json!({ "policy": "orca", "checkpoint": "x.bpk" }), "checkpoint"),
            (json!({ "episodes": 0 }), "episodes"),
            (json!({ "forecast": { "kind": "oracle" }, "env": { "world": { "robot_visible": true } } }), "forecast"),
        ] {
            let err = eval.prepare(&config).expect_err(field);
            assert_eq!(err.field.as_deref(), Some(field), "{config}: {err:?}");
        }
        assert!(train.prepare(&json!({})).is_ok(), "the defaults are valid");
        let compact = train.prepare(&json!({ "policy": "compact" })).expect("a preset's name");
        assert_eq!(
            compact.canonical["policy"],
            serde_json::to_value(crate::nav::network::PolicyConfig::compact()).expect("json")
        );
        let err = train.prepare(&json!({ "policy": "huge" })).expect_err("unknown preset");
        assert_eq!(err.field.as_deref(), Some("policy"), "{err:?}");
        let mut sizes = serde_json::to_value(crate::nav::network::PolicyConfig::compact()).expect("json");
        sizes["entity_features"] = json!("distances");
        let err = train.prepare(&json!({ "policy": sizes })).expect_err("unknown entity features");
        assert_eq!(err.field.as_deref(), Some("policy"), "{err:?}");
        assert!(err.message.contains("distances"), "{err:?}");
    }
}
