//! A warm start by behaviour cloning: demonstrations of a rule-based policy (DSOA or ORCA) on
//! training cases, the actor's mean fitted to its commands and the critic to their returns.
//!
//! CrowdNav pre-trains its value network by imitating ORCA before reinforcement learning
//! (RL.md); Section V's recurrent PPO starts from a random network. This warm start is
//! ours, off unless `warm_start` is set. Demonstrations come in chunks of one episode
//! limit (`time_limit / dt` steps) in which every environment starts a fresh episode, so
//! the GRU replays each chunk from a zero state, as PPO replays its rollouts. The actor
//! learns every demonstrated step (squared error of the mean against the teacher's
//! command clipped to v_max; the log-std is left at `policy.log_std_init`); the critic
//! learns the discounted return of each episode that ended inside its chunk (a timeout
//! counts only where `ppo.time_limit` is `terminal`, since its state's worth is unknown
//! otherwise).

use std::sync::Arc;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use rand::Rng;
#[cfg(test)]
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::config::{NavTrainConfig, WarmStart, WarmStartReport, max_entities};
use super::error::TrainError;
use super::features::FeatureLayout;
use super::gae::Gae;
use super::navigator::LearnedPolicy;
use super::navigator::clip_norm;
use super::network::PolicyNet;
use super::ppo::{
    PARALLEL_PARTS, PpoError, TimeLimit, adam, clipped_step, gradients_in_parts, replay, tensor1, tensor2,
};
use super::rollout::{ACTION_DIM, Minibatch, RolloutBuffer, RolloutConfig, StepRecord};
use crate::job::ConfigError;
use crate::sim::env::{Outcome, VecEnv};
use crate::sim::eval::NavEvalConfig;
use crate::sim::forecast::Forecaster;
use crate::sim::policy::{Policy, PolicyName};

/// One chunk of demonstrations: the teacher's commands as actions, the rewards'
/// discounted returns, and which steps' returns the critic may learn.
struct Chunk {
    rollout: RolloutBuffer,
    /// `[n_steps * n_envs]`, row `t * n_envs + e`: the step's episode ended inside the chunk.
    value_known: Vec<bool>,
}

/// A teacher's demonstrations in chunks of one episode limit.
pub struct Demonstrations {
    chunks: Vec<Chunk>,
    /// How the episodes that ended inside the chunks ended, whoever drove.
    outcomes: Vec<Outcome>,
}

impl Demonstrations {
    /// The variance of the returns the critic learns (1 where there are fewer than two).
    fn return_variance(&self) -> f64 {
        let known = self.chunks.iter().flat_map(|c| {
            c.rollout.returns().iter().zip(&c.value_known).filter(|(_, known)| **known).map(|(&r, _)| f64::from(r))
        });
        let (n, sum, squares) = known.fold((0.0, 0.0, 0.0), |(n, s, q), r| (n + 1.0, s + r, q + r * r));
        match 2.0 <= n {
            true => (squares / n - (sum / n).powi(2)).max(1e-6),
            false => 1.0,
        }
    }

    /// Env steps demonstrated.
    pub fn env_steps(&self) -> u64 {
        self.chunks.iter().map(|c| (c.rollout.config().n_steps * c.rollout.config().n_envs) as u64).sum()
    }

    /// The driver's success rate over the episodes that ended, percent (NaN if none did).
    pub fn driver_sr_pct(&self) -> f64 {
        crate::sim::metrics::success_rate_pct(&self.outcomes)
    }

    /// Adds `more`'s chunks (its outcomes are its driver's, not kept).
    pub fn extend(&mut self, more: Demonstrations) {
        self.chunks.extend(more.chunks);
    }
}

/// Steps in one chunk: the episode limit, `ceil(time_limit / dt)`.
fn chunk_steps(config: &NavTrainConfig) -> usize {
    (config.env.time_limit / config.env.world.dt).ceil().max(1.0) as usize
}

/// The teacher's labels on training cases drawn from `rng`, at least
/// `warm.demo_env_steps` env steps, driven by the teacher or, given one, by `student`
/// (a non-autodiff network acting with mean actions).
pub fn demonstrate(
    config: &NavTrainConfig,
    warm: &WarmStart,
    forecaster: &Arc<dyn Forecaster>,
    student: Option<&PolicyNet>,
    rng: &mut ChaCha8Rng,
    pool: &rayon::ThreadPool,
) -> Result<Demonstrations, TrainError> {
    let (n_envs, steps) = (config.ppo.n_envs, chunk_steps(config));
    let chunks = warm.demo_env_steps.div_ceil((n_envs * steps) as u64);
    let mut demos = Demonstrations { chunks: Vec::new(), outcomes: Vec::new() };
    for _ in 0..chunks {
        let case_seed = rng.random::<u64>() >> 1;
        let mut drivers = match student {
            Some(net) => Some(students(config, net)?),
            None => None,
        };
        let labels = teachers(config, warm.teacher, forecaster, n_envs);
        let chunk = demonstrate_chunk(
            config,
            labels,
            drivers.as_deref_mut(),
            forecaster,
            case_seed,
            &mut demos.outcomes,
            pool,
        )?;
        demos.chunks.push(chunk);
    }
    Ok(demos)
}

/// `net` acting with mean actions, one policy per environment.
fn students(config: &NavTrainConfig, net: &PolicyNet) -> Result<Vec<Box<dyn Policy>>, TrainError> {
    (0..config.ppo.n_envs)
        .map(|_| {
            let policy = LearnedPolicy::new(net.clone(), &config.env)
                .map_err(|err| TrainError::Config(ConfigError::whole(err.to_string())))?;
            Ok(Box::new(policy) as Box<dyn Policy>)
        })
        .collect()
}

/// `teacher`'s policies with `nav.eval`'s default settings, one per environment.
fn teachers(
    config: &NavTrainConfig,
    teacher: PolicyName,
    forecaster: &Arc<dyn Forecaster>,
    n: usize,
) -> Vec<Box<dyn Policy>> {
    let eval = NavEvalConfig { policy: teacher, env: config.env.clone(), ..NavEvalConfig::default() };
    let navigator = eval.baseline(forecaster.clone()).expect("the warm start's teacher is validated rule-based");
    (0..n).map(|_| (navigator.make)()).collect()
}

/// One chunk: every environment starts a fresh case (`case_seed`, `case_seed + 1`, ...);
/// `labels` give every step's recorded action, `drivers` (if any, else the labels) the
/// executed one.
fn demonstrate_chunk(
    config: &NavTrainConfig,
    mut labels: Vec<Box<dyn Policy>>,
    mut drivers: Option<&mut [Box<dyn Policy>]>,
    forecaster: &Arc<dyn Forecaster>,
    case_seed: u64,
    outcomes: &mut Vec<Outcome>,
    pool: &rayon::ThreadPool,
) -> Result<Chunk, TrainError> {
    let (n, steps) = (config.ppo.n_envs, chunk_steps(config));
    let layout = FeatureLayout::new(
        max_entities(&config.env.scenario),
        config.env.predict_steps,
        config.policy.entity_features,
    )?;
    let sizes = RolloutConfig { n_steps: steps, n_envs: n, hidden: config.policy.gru_hidden };
    let mut rollout = RolloutBuffer::new(sizes, layout)?;
    let mut envs = VecEnv::new(config.effective_env(), forecaster.clone(), n, case_seed)?;
    let mut value_known = vec![false; steps * n];
    let mut episode_start = vec![0usize; n];
    let v_max = config.env.scenario.robot_v_max;
    let zeros = vec![0.0f32; n];
    for t in 0..steps {
        let features = rollout.features_mut(t)?;
        for (e, outcome) in envs.outcomes().iter().enumerate() {
            features.set(e, &outcome.observation)?;
        }
        let act = |policies: &mut [Box<dyn Policy>]| -> Vec<_> {
            policies.iter_mut().zip(envs.outcomes()).map(|(p, o)| clip_norm(p.act(&o.observation), v_max)).collect()
        };
        let labelled = act(&mut labels);
        let actions: Vec<f32> = labelled.iter().flat_map(|c| [c.x as f32, c.y as f32]).collect();
        let commands = match drivers.as_deref_mut() {
            Some(drivers) => act(drivers),
            None => labelled,
        };
        let stepped = envs.step(&commands, pool)?;
        let rewards: Vec<f32> = stepped.iter().map(|o| o.reward as f32).collect();
        let dones: Vec<bool> = stepped.iter().map(|o| o.done).collect();
        for (e, outcome) in stepped.iter().enumerate().filter(|(_, o)| o.done) {
            outcomes.push(outcome.info.outcome);
            let known = outcome.info.outcome != Outcome::Timeout || config.ppo.time_limit == TimeLimit::Terminal;
            for s in episode_start[e]..=t {
                value_known[s * n + e] = known;
            }
            episode_start[e] = t + 1;
            labels[e].reset();
            if let Some(drivers) = drivers.as_deref_mut() {
                drivers[e].reset();
            }
        }
        let record =
            StepRecord { actions: &actions, log_probs: &zeros, values: &zeros, rewards: &rewards, dones: &dones };
        rollout.record(t, &record)?;
    }
    // Values 0 and lambda 1: GAE's returns are the discounted sums of the rewards to each
    // episode's end (to the chunk's end for the episodes it cut, which the critic skips).
    rollout.compute_advantages(&Gae::new(config.ppo.gamma as f32, 1.0)?, &zeros, false)?;
    Ok(Chunk { rollout, value_known })
}

/// `net` (fresh, on the autodiff `device`) warm-started as `config.warm_start` asks: fitted to the
/// teacher's demonstrations, then through its `dagger_rounds` DAgger rounds, telling
/// `on_progress` the work done of its total.
pub fn warm_start(
    net: PolicyNet,
    config: &NavTrainConfig,
    forecaster: &Arc<dyn Forecaster>,
    rng: &mut ChaCha8Rng,
    pool: &rayon::ThreadPool,
    device: &Device,
    on_progress: &mut (dyn FnMut(u64, u64) + Send),
) -> Result<(PolicyNet, WarmStartReport), TrainError> {
    let warm = config.warm_start.as_ref().ok_or_else(|| ConfigError::field("warm_start", "asks for none"))?;
    let mut demos = demonstrate(config, warm, forecaster, None, rng, pool)?;
    let teacher_sr_pct = demos.driver_sr_pct();
    // Progress counts chunk passes of the fits, the bulk of the work: fit k goes over
    // k + 1 rounds of demonstrations `epochs` times (the demonstrations cost seconds).
    let rounds = warm.dagger_rounds as u64 + 1;
    let total = warm.epochs as u64 * demos.chunks.len() as u64 * rounds * (rounds + 1) / 2;
    let mut done = 0;
    let mut on_chunk = || {
        done += 1;
        on_progress(done, total);
    };
    let (mut net, first) = pool.install(|| fit(net, &demos, config, warm, rng, device, &mut on_chunk))?;
    let mut last = first;
    let mut student_sr_pct = None;
    for _ in 0..warm.dagger_rounds {
        let driven = demonstrate(config, warm, forecaster, Some(&net.valid()), rng, pool)?;
        student_sr_pct = Some(driven.driver_sr_pct());
        demos.extend(driven);
        (net, last) = pool.install(|| fit(net, &demos, config, warm, rng, device, &mut on_chunk))?;
    }
    let report = WarmStartReport {
        demo_env_steps: demos.env_steps(),
        teacher_sr_pct,
        student_sr_pct,
        first_action_mse: first.first_action_mse,
        last_action_mse: last.last_action_mse,
        last_value_mse: last.last_value_mse,
    };
    Ok((net, report))
}

/// One minibatch part with the critic's weights of its rows.
struct Part {
    batch: Minibatch,
    /// `[n_steps * m]`, 1 where the return is known.
    value_weight: Vec<f32>,
}

/// The loss terms of one part: squared action error over its rows and squared value
/// error over those whose return is known.
#[derive(Debug, Clone, Copy, Default)]
struct PartLoss {
    action_mse: f64,
    rows: f64,
    value_mse: f64,
    value_rows: f64,
}

/// The errors of one fit.
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    /// Mean squared action error over the first epoch.
    pub first_action_mse: f64,
    /// The same over the last epoch.
    pub last_action_mse: f64,
    /// The critic's mean squared error over the last epoch.
    pub last_value_mse: f64,
}

/// `net` fitted to `demos`: `warm.epochs` passes, each over every chunk in a shuffled
/// order cut into `ppo.minibatches` minibatches of whole sequences, with the PPO
/// update's global gradient clip and a fresh Adam; `on_chunk` after each chunk's pass.
pub fn fit(
    net: PolicyNet,
    demos: &Demonstrations,
    config: &NavTrainConfig,
    warm: &WarmStart,
    rng: &mut ChaCha8Rng,
    device: &Device,
    on_chunk: &mut (dyn FnMut() + Send),
) -> Result<(PolicyNet, Fit), TrainError> {
    let mut net = crate::tensor::init::materialised(net);
    let mut optimizer: ModuleOptimizer = adam(&config.ppo);
    let mut epochs = Vec::with_capacity(warm.epochs);
    let mut order: Vec<usize> = (0..demos.chunks.len()).collect();
    let value_scale = warm.value_coef / demos.return_variance();
    for _ in 0..warm.epochs {
        order.shuffle(rng);
        let mut epoch = EpochSums::default();
        for &c in &order {
            let chunk = &demos.chunks[c];
            for minibatch in chunk.rollout.minibatch_parts(config.ppo.minibatches, PARALLEL_PARTS, rng)? {
                let parts: Vec<Part> = minibatch.into_iter().map(|batch| with_value_weights(batch, chunk)).collect();
                let steps = chunk.rollout.config().n_steps;
                let (next, terms) = step(net, &mut optimizer, &parts, steps, config, (warm.lr, value_scale), device)?;
                net = next;
                epoch.add(&terms);
            }
            on_chunk();
        }
        epochs.push(epoch);
    }
    let (first, last) = (epochs.first().copied().unwrap_or_default(), epochs.last().copied().unwrap_or_default());
    let fit = Fit {
        first_action_mse: first.action_mse(),
        last_action_mse: last.action_mse(),
        last_value_mse: last.value_mse(),
    };
    Ok((net, fit))
}

/// Sums of an epoch's losses, weighted by rows.
#[derive(Debug, Clone, Copy, Default)]
struct EpochSums {
    action: f64,
    rows: f64,
    value: f64,
    value_rows: f64,
}

impl EpochSums {
    fn add(&mut self, terms: &[PartLoss]) {
        for loss in terms {
            self.action += loss.action_mse * loss.rows;
            self.rows += loss.rows;
            self.value += loss.value_mse * loss.value_rows;
            self.value_rows += loss.value_rows;
        }
    }

    fn action_mse(&self) -> f64 {
        self.action / self.rows
    }

    fn value_mse(&self) -> f64 {
        self.value / self.value_rows
    }
}

fn with_value_weights(batch: Minibatch, chunk: &Chunk) -> Part {
    let n = chunk.rollout.config().n_envs;
    let steps = chunk.rollout.config().n_steps;
    let value_weight = (0..steps)
        .flat_map(|t| batch.envs.iter().map(move |&e| t * n + e))
        .map(|row| f32::from(u8::from(chunk.value_known[row])))
        .collect();
    Part { batch, value_weight }
}

/// One gradient step on one minibatch (its parts side by side); each part's loss.
fn step(
    net: PolicyNet,
    optimizer: &mut ModuleOptimizer,
    parts: &[Part],
    steps: usize,
    config: &NavTrainConfig,
    (lr, value_scale): (f64, f64),
    device: &Device,
) -> Result<(PolicyNet, Vec<PartLoss>), TrainError> {
    let all = parts.iter().map(|p| p.batch.envs.len()).sum::<usize>().max(1) as f64;
    let (grads, terms) = gradients_in_parts(
        &net,
        parts,
        |part| part.batch.envs.len() as f64 / all,
        |net, part| part_loss(net, part, steps, value_scale, device),
    )?;
    let (net, _) = clipped_step(net, optimizer, grads, config.ppo.max_grad_norm, lr)?;
    Ok((net, terms.into_iter().map(|(loss, _)| loss).collect()))
}

/// The cloning loss of one part: the mean over its rows of the squared action error,
/// plus `value_scale` times the mean squared value error over the rows whose return is known.
fn part_loss(
    net: &PolicyNet,
    part: &Part,
    steps: usize,
    value_scale: f64,
    device: &Device,
) -> Result<(Tensor<1>, PartLoss), PpoError> {
    let batch = &part.batch;
    let rows = steps * batch.envs.len();
    let (mean, _, value) = replay(net, batch, steps, device);
    let target = tensor2(&batch.actions, [rows, ACTION_DIM], device);
    let action = (mean - target).powi_scalar(2).sum_dim(1).reshape([rows]).mean();
    let weight = tensor1(&part.value_weight, device);
    let value_rows = part.value_weight.iter().map(|&w| f64::from(w)).sum::<f64>();
    let squared = (value - tensor1(&batch.returns, device)).powi_scalar(2);
    let value = (squared * weight).sum().div_scalar(value_rows.max(1.0) as f32);
    let total = action.clone() + value.clone().mul_scalar(value_scale as f32);
    let loss = PartLoss { action_mse: scalar(action), rows: rows as f64, value_mse: scalar(value), value_rows };
    match loss.action_mse.is_finite() && loss.value_mse.is_finite() {
        true => Ok((total, loss)),
        false => Err(PpoError::Diverged(format!("behaviour cloning's loss {loss:?}"))),
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    f64::from(t.detach().into_scalar::<f32>())
}

/// The mean squared action error (summed over both axes) of `net`'s mean actions on
/// `demos`, each chunk replayed from a zero state (without autodiff).
#[cfg(test)]
pub fn action_error(net: &PolicyNet, demos: &Demonstrations) -> Result<f64, TrainError> {
    let (net, device) = (&net.valid(), &Device::flex());
    let mut sums = EpochSums::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    for chunk in &demos.chunks {
        let steps = chunk.rollout.config().n_steps;
        for part in chunk.rollout.minibatches(1, &mut rng)? {
            let part = with_value_weights(part, chunk);
            let (_, loss) = part_loss(net, &part, steps, 0.0, device)?;
            sums.add(&[loss]);
        }
    }
    Ok(sums.action_mse())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::config::TrainSchedule;
    use crate::nav::train::Trainer;
    use crate::nav::train::tests::{cv, tiny_policy};
    use crate::sim::env::EnvConfig;

    fn pool() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool")
    }

    /// The default crowd with short episodes (20 s: 80-step chunks) and few environments.
    fn config(warm: WarmStart) -> NavTrainConfig {
        let env = EnvConfig { time_limit: 20.0, ..EnvConfig::default() };
        let mut config =
            NavTrainConfig { env, policy: tiny_policy(), warm_start: Some(warm), ..NavTrainConfig::default() };
        config.ppo.n_envs = 8;
        config.train = TrainSchedule { total_env_steps: 240, eval_episodes: 0, ..TrainSchedule::default() };
        config
    }

    /// Cloning DSOA lowers the mean squared action error on demonstrations it was not
    /// fitted to (other cases), from the random network's: the actor learns the teacher.
    #[test]
    fn cloning_lowers_the_action_error_on_held_out_demonstrations() {
        let warm = WarmStart { demo_env_steps: 8 * 80 * 4, epochs: 8, lr: 3e-3, ..WarmStart::default() };
        let config = config(warm.clone());
        let (pool, device) = (pool(), crate::tensor::device::training_device());
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        let held_out = demonstrate(&config, &warm, &cv(), None, &mut rng, &pool).expect("demonstrations");
        assert_eq!(held_out.env_steps(), 8 * 80 * 4);
        assert!(50.0 < held_out.driver_sr_pct(), "DSOA succeeds {} %", held_out.driver_sr_pct());
        let fresh = crate::tensor::init::seeded(&device, 0, || PolicyNet::new(&config.policy, &device));
        let before = action_error(&fresh, &held_out).expect("error");
        let trainer = Trainer::new(config, 3, cv(), &pool).expect("warm-started");
        let after = action_error(trainer.net(), &held_out).expect("error");
        let report = trainer.progress().warm_start.expect("a report");
        eprintln!("held-out action error {before:.4} -> {after:.4}; {report:?}");
        assert!(after < 0.5 * before, "held-out action error {before} before, {after} after ({report:?})");
        assert!(report.last_action_mse < report.first_action_mse, "{report:?}");
        assert!(report.last_value_mse.is_finite(), "{report:?}");
    }

    /// The same seed gives the same warm-started network; another seed another.
    #[test]
    fn the_warm_start_is_seeded() {
        let warm = WarmStart { demo_env_steps: 8 * 80, epochs: 1, ..WarmStart::default() };
        let pool = pool();
        let report = |seed| Trainer::new(config(warm.clone()), seed, cv(), &pool).expect("warm").progress().warm_start;
        assert_eq!(report(1), report(1));
        assert_ne!(report(1), report(2));
    }

    /// A DAgger round drives the fitted network, labels what it meets with the teacher's
    /// commands and fits again on both: twice the demonstrations, the student's success
    /// rate reported.
    #[test]
    fn a_dagger_round_adds_the_students_states_labelled_by_the_teacher() {
        let warm = WarmStart { demo_env_steps: 8 * 80, epochs: 2, dagger_rounds: 1, ..WarmStart::default() };
        let mut seen = Vec::new();
        let mut on_progress = |done, total| seen.push((done, total));
        let trainer = Trainer::new_watched(config(warm), 4, cv(), &pool(), &mut on_progress).expect("warm-started");
        // One chunk a round, two epochs a fit: 2 passes, then 2 over both rounds' chunks.
        assert_eq!(seen, [(1, 6), (2, 6), (3, 6), (4, 6), (5, 6), (6, 6)], "progress goes once to its whole");
        let report = trainer.progress().warm_start.expect("a report");
        assert_eq!(report.demo_env_steps, 2 * 8 * 80, "{report:?}");
        let student = report.student_sr_pct.expect("a DAgger round drove");
        assert!((0.0..=100.0).contains(&student) && report.teacher_sr_pct.is_finite(), "{report:?}");
    }

    #[test]
    fn a_teacher_that_is_not_rule_based_is_refused_naming_the_field() {
        let mut config = config(WarmStart { teacher: PolicyName::Rl, ..WarmStart::default() });
        assert_eq!(config.validate().expect_err("rl").field.as_deref(), Some("warm_start.teacher"));
        config.warm_start = Some(WarmStart { epochs: 0, ..WarmStart::default() });
        assert_eq!(config.validate().expect_err("epochs").field.as_deref(), Some("warm_start.epochs"));
        let parsed: Result<NavTrainConfig, _> =
            serde_json::from_value(serde_json::json!({"warm_start": {"teacher": "sfm"}}));
        assert!(parsed.is_err());
    }
}
