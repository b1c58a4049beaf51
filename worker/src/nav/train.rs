//! The training loop of the navigator: rollouts of `n_steps x n_envs` on a [`VecEnv`], GAE, a PPO update, and a report per update.
//! Section V's recurrent PPO with CrowdNav++'s conventions (RL.md); the `nav.train` job kind wraps this library-level trainer.
//!
//! One iteration ([`Trainer::iterate`]):
//! 1. For each of `n_steps` steps, the current observations become features, the network
//!    (the learner's parameters on the inner, non-autodiff device via `.valid()`) gives the
//!    Gaussian's mean, log-std and the value; an action is sampled with standard normal
//!    noise from the trainer's seeded ChaCha8 stream (Box-Muller), and stored UNCLIPPED
//!    with its log-prob, as CrowdNav++ does; the env receives it with its norm clipped to
//!    the robot's v_max (holonomic velocity, m/s). The GRU state is kept per environment
//!    and zeroed where an episode ended, so the next step starts from zeros (the
//!    rollout's replay resets at the same places).
//! 2. The bootstrap value of the state after the last step (the GRU state is not
//!    advanced by it); GAE with timeouts terminal; advantages normalised over the whole
//!    batch (CrowdNav++; CleanRL normalises per minibatch).
//! 3. [`Ppo::update`].
//!
//! Each update reports the mean undiscounted return and the success / collision (human or
//! obstacle) / timeout rates over the last 100 finished episodes, the update's stats and
//! the env steps per second of the whole iteration. Everything random comes from the seed
//! (streams below), so two runs with the same seed and initial network are identical.
//!
//! Segments: every `train.checkpoint_every` updates (and when a trainer starts or resumes)
//! the environments restart on fresh cases, the GRU states are zeroed and the action and
//! shuffling streams are re-derived from (seed, update). Episodes in flight at a segment
//! boundary are dropped (their last rollout was bootstrapped with the critic, so no
//! update sees a false terminal). This is what makes a run resumed from the checkpoint of
//! a boundary bit-identical to the uninterrupted run; the cost is about one truncated
//! episode per environment per segment.

use std::collections::VecDeque;
use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::checkpoint::PolicyHeader;
use super::config::{
    EpisodeEnd, NavTrainConfig, RECENT_EPISODES, TrainProgress, ValScore, WarmStartReport, max_entities,
};
use super::distribution::{log_prob_f64, sample_f64};
pub use super::error::TrainError;
use super::features::{FeatureBatch, FeatureLayout};
use super::gae::Gae;
use super::imitation;
use super::navigator::clip_norm;
use super::network::PolicyNet;
use super::ppo::{Ppo, SequenceInput, TimeLimit, UpdateStats};
use super::rollout::{ACTION_DIM, RolloutBuffer, RolloutConfig, StepRecord};
use crate::job::ConfigError;
use crate::sim::env::{Observation, Outcome, VecEnv};
use crate::sim::forecast::Forecaster;
use crate::sim::geometry::Vec2;
use crate::sim::metrics::{collision_rate_pct, success_rate_pct, timeout_rate_pct};
use crate::sim::reward::RewardTerms;
use crate::tensor::checkpoint::{self, Decoded};
use crate::tensor::to_host;

/// Random streams of a run, all from its seed.
pub mod streams {
    /// Parameter initialisation (the device's seed).
    pub const INIT: u64 = 1;
    /// Action noise.
    pub const ACTIONS: u64 = 2;
    /// Minibatch shuffling.
    pub const SHUFFLE: u64 = 3;
    /// The environments' case seeds.
    pub const CASES: u64 = 4;
    /// The warm start's demonstration cases and shuffling.
    pub const DEMOS: u64 = 5;
}

/// One update's report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpdateReport {
    /// 1-based update number.
    pub update: u64,
    /// Env steps taken so far (all environments).
    pub env_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Mean undiscounted return of the last [`RECENT_EPISODES`] finished episodes (NaN before the first).
    pub mean_return: f64,
    /// Their success rate.
    pub success_rate: f64,
    /// Their collision rate (humans and obstacles).
    pub collision_rate: f64,
    /// Their timeout rate.
    pub timeout_rate: f64,
    /// Their reward's terms, each an episode mean (`None` before the first episode).
    pub reward_terms: Option<RewardTerms>,
    /// The policy's standard deviation, m/s, the mean over the action's two axes.
    pub sigma: f64,
    /// Mean norm of the sampled (unclipped) actions over the rollout, m/s.
    pub mean_action_norm: f64,
    /// Mean commanded speed (the action clipped to v_max) over the rollout, m/s.
    pub mean_speed: f64,
    /// The PPO update's stats.
    pub stats: UpdateStats,
    /// The learning rate the update stepped with.
    pub lr: f64,
    /// Env steps per second of this iteration (rollout and update).
    pub steps_per_second: f64,
    /// Seconds of this iteration spent collecting the rollout.
    pub rollout_seconds: f64,
    /// Seconds spent in the update.
    pub update_seconds: f64,
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// Every update's report, in order.
    pub updates: Vec<UpdateReport>,
    /// Whether the callback stopped the run before the budget was spent.
    pub stopped_early: bool,
}

/// The acting network's outputs for one step, on the host.
struct Acted {
    /// `[n_envs, 2]`.
    mean: Vec<f32>,
    /// `[2]`.
    log_std: Vec<f32>,
    /// `[n_envs]`.
    values: Vec<f32>,
    /// The GRU state after the step, `[n_envs, gru_hidden]`.
    hidden: Vec<f32>,
}

/// How the robot moved over one rollout: sums over its steps and environments.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Motion {
    action_norm: f64,
    speed: f64,
    steps: usize,
}

impl Motion {
    fn mean(total: f64, steps: usize) -> f64 {
        match steps {
            0 => f64::NAN,
            n => total / n as f64,
        }
    }
}

/// The training state between iterations.
pub struct Trainer {
    config: NavTrainConfig,
    seed: u64,
    forecaster: Arc<dyn Forecaster>,
    ppo: Ppo,
    envs: VecEnv,
    /// The update the current segment started at.
    segment: u64,
    rollout: RolloutBuffer,
    gae: Gae,
    noise: ChaCha8Rng,
    hidden: Vec<f32>,
    running_returns: Vec<f64>,
    running_terms: Vec<RewardTerms>,
    recent: VecDeque<EpisodeEnd>,
    motion: Motion,
    log_std: [f32; ACTION_DIM],
    updates: u64,
    env_steps: u64,
    episodes: u64,
    train_seconds: f64,
    warm_start: Option<WarmStartReport>,
    selected: Option<ValScore>,
}

/// `seed`'s random stream `stream`.
fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// What a segment starting at an update begins with, all from (seed, update).
struct Segment {
    /// The environments, reset to the segment's own cases.
    envs: VecEnv,
    /// The action noise.
    noise: ChaCha8Rng,
    /// The seed of the minibatch shuffling.
    shuffle_seed: u64,
}

impl Segment {
    fn at(
        config: &NavTrainConfig,
        seed: u64,
        update: u64,
        forecaster: &Arc<dyn Forecaster>,
    ) -> Result<Self, TrainError> {
        let case_seed = segment_rng(seed, streams::CASES, update).random::<u64>() >> 1;
        let envs = VecEnv::new(config.effective_env(), forecaster.clone(), config.ppo.n_envs, case_seed)?;
        let noise = segment_rng(seed, streams::ACTIONS, update);
        Ok(Self { envs, noise, shuffle_seed: segment_rng(seed, streams::SHUFFLE, update).random() })
    }
}

/// `seed`'s stream `stream` for the segment starting at `update` (streams are below 16).
fn segment_rng(seed: u64, stream: u64, update: u64) -> ChaCha8Rng {
    stream_rng(seed, stream + 16 * update)
}

impl Trainer {
    /// A trainer with a fresh network initialised from `seed`, its observations carrying
    /// `forecaster`'s forecasts (the one `config.forecast` names), warm-started on `pool`
    /// if `config.warm_start` asks.
    pub fn new(
        config: NavTrainConfig,
        seed: u64,
        forecaster: Arc<dyn Forecaster>,
        pool: &rayon::ThreadPool,
    ) -> Result<Self, TrainError> {
        Self::new_watched(config, seed, forecaster, pool, &mut |_, _| {})
    }

    /// [`Trainer::new`], telling `on_warm_start` the warm start's work done of its total.
    pub fn new_watched(
        config: NavTrainConfig,
        seed: u64,
        forecaster: Arc<dyn Forecaster>,
        pool: &rayon::ThreadPool,
        on_warm_start: &mut (dyn FnMut(u64, u64) + Send),
    ) -> Result<Self, TrainError> {
        config.validate()?;
        let device = crate::tensor::device::training_device();
        let init_seed = stream_rng(seed, streams::INIT).random();
        let net = crate::tensor::init::seeded(&device, init_seed, || PolicyNet::new(&config.policy, &device));
        if config.warm_start.is_none() {
            return Self::with_net(config, seed, net, device, forecaster);
        }
        let mut rng = stream_rng(seed, streams::DEMOS);
        let (net, report) = imitation::warm_start(net, &config, &forecaster, &mut rng, pool, &device, on_warm_start)?;
        let progress = TrainProgress { warm_start: Some(report), ..TrainProgress::default() };
        Self::build(config, seed, net, device, forecaster, progress)
    }

    /// A trainer starting from `net` on the autodiff `device`.
    pub fn with_net(
        config: NavTrainConfig,
        seed: u64,
        net: PolicyNet,
        device: Device,
        forecaster: Arc<dyn Forecaster>,
    ) -> Result<Self, TrainError> {
        Self::build(config, seed, net, device, forecaster, TrainProgress::default())
    }

    /// A trainer at `progress`, its first segment starting there.
    fn build(
        config: NavTrainConfig,
        seed: u64,
        net: PolicyNet,
        device: Device,
        forecaster: Arc<dyn Forecaster>,
        progress: TrainProgress,
    ) -> Result<Self, TrainError> {
        config.validate()?;
        if net.config != config.policy {
            return Err(ConfigError::field("policy", "differs from the network's sizes").into());
        }
        let n_envs = config.ppo.n_envs;
        let hidden = config.policy.gru_hidden;
        let layout = FeatureLayout::new(
            max_entities(&config.env.scenario),
            config.env.predict_steps,
            config.policy.entity_features,
        )?;
        let rollout = RolloutBuffer::new(RolloutConfig { n_steps: config.ppo.n_steps, n_envs, hidden }, layout)?;
        let gae = Gae::new(config.ppo.gamma as f32, config.ppo.lambda as f32)?;
        let segment = Segment::at(&config, seed, progress.updates, &forecaster)?;
        let ppo = Ppo::new(config.ppo.clone(), net, device, segment.shuffle_seed)?;
        Ok(Self {
            seed,
            forecaster,
            ppo,
            envs: segment.envs,
            segment: progress.updates,
            rollout,
            gae,
            noise: segment.noise,
            hidden: vec![0.0; n_envs * hidden],
            running_returns: vec![0.0; n_envs],
            running_terms: vec![RewardTerms::default(); n_envs],
            recent: progress.recent.into_iter().collect(),
            motion: Motion::default(),
            log_std: [f32::NAN; ACTION_DIM],
            updates: progress.updates,
            env_steps: progress.env_steps,
            episodes: progress.episodes,
            train_seconds: progress.train_seconds,
            warm_start: progress.warm_start,
            selected: progress.selected,
            config,
        })
    }

    /// A trainer continuing from `checkpoint` (with its optimizer state) on the autodiff
    /// `device`: a new segment starts at the checkpoint's update count.
    pub fn resume(
        config: NavTrainConfig,
        seed: u64,
        checkpoint: Decoded<PolicyNet>,
        device: Device,
        forecaster: Arc<dyn Forecaster>,
    ) -> Result<Self, TrainError> {
        // The schedule may change (a longer budget, say); what was trained may not.
        let stored = &checkpoint.header.config;
        let same = (&stored.env, &stored.forecast, &stored.policy, &stored.ppo, &stored.warm_start)
            == (&config.env, &config.forecast, &config.policy, &config.ppo, &config.warm_start);
        if !same {
            return Err(TrainError::Resume(
                "the stored checkpoint was trained with another env, forecast, policy, ppo or warm_start".into(),
            ));
        }
        let progress = checkpoint.header.progress;
        let mut trainer = Self::build(config, seed, checkpoint.model, device, forecaster, progress)?;
        if let Some(record) = checkpoint.optimizer {
            trainer.ppo.restore_optimizer(record)?;
        }
        Ok(trainer)
    }

    /// Starts a segment at the current update: fresh cases, zero GRU states, the action
    /// and shuffling streams of (seed, update); episodes in flight are dropped.
    fn start_segment(&mut self) -> Result<(), TrainError> {
        let segment = Segment::at(&self.config, self.seed, self.updates, &self.forecaster)?;
        self.envs = segment.envs;
        self.segment = self.updates;
        self.noise = segment.noise;
        self.ppo.reseed(segment.shuffle_seed);
        self.hidden.fill(0.0);
        self.running_returns.fill(0.0);
        self.running_terms.fill(RewardTerms::default());
        Ok(())
    }

    /// The config.
    pub fn config(&self) -> &NavTrainConfig {
        &self.config
    }

    /// The forecaster the observations carry the forecasts of.
    pub fn forecaster(&self) -> Arc<dyn Forecaster> {
        self.forecaster.clone()
    }

    /// How far training has come.
    pub fn progress(&self) -> TrainProgress {
        TrainProgress {
            updates: self.updates,
            env_steps: self.env_steps,
            episodes: self.episodes,
            recent: self.recent.iter().copied().collect(),
            train_seconds: self.train_seconds,
            warm_start: self.warm_start,
            selected: self.selected,
        }
    }

    /// Records a validation score; whether it beats every one before (the current
    /// policy is then the best so far).
    pub fn offer_selection(&mut self, score: ValScore) -> bool {
        let best = self.selected.is_none_or(|best| score.beats(&best));
        if best {
            self.selected = Some(score);
        }
        best
    }

    /// A checkpoint of the current state: with Adam's state to resume from, or without
    /// it as the final policy.
    pub fn checkpoint(&self, with_optimizer: bool) -> Result<Vec<u8>, TrainError> {
        let header = PolicyHeader { config: self.config.clone(), progress: self.progress() };
        let optimizer = with_optimizer.then(|| self.ppo.optimizer());
        Ok(checkpoint::encode(&header, self.ppo.net(), optimizer)?)
    }

    /// The network being trained.
    pub fn net(&self) -> &PolicyNet {
        self.ppo.net()
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// One rollout and one PPO update.
    pub fn iterate(&mut self, pool: &rayon::ThreadPool) -> Result<UpdateReport, TrainError> {
        if self.updates != self.segment && self.updates.is_multiple_of(self.config.train.checkpoint_every) {
            self.start_segment()?;
        }
        let started = Instant::now();
        let bootstrap = self.collect(pool)?;
        self.rollout.compute_advantages(&self.gae, &bootstrap, true)?;
        let collected = Instant::now();
        let lr = self.config.ppo.lr_at(self.updates, self.config.updates());
        let stats = self.ppo.update(&self.rollout, lr)?;
        let rollout_seconds = (collected - started).as_secs_f64();
        let update_seconds = collected.elapsed().as_secs_f64();
        self.updates += 1;
        let steps = self.config.steps_per_update();
        self.env_steps += steps;
        self.train_seconds += rollout_seconds + update_seconds;
        Ok(self.report(stats, steps as f64 / (rollout_seconds + update_seconds), rollout_seconds, update_seconds))
    }

    /// Fills the rollout; returns the bootstrap values of the states after its last step.
    fn collect(&mut self, pool: &rayon::ThreadPool) -> Result<Vec<f32>, TrainError> {
        let acting = self.ppo.net().valid();
        let device = Device::flex();
        self.rollout.clear();
        self.rollout.set_initial_hidden(&self.hidden)?;
        self.motion = Motion::default();
        for t in 0..self.config.ppo.n_steps {
            self.observe(t)?;
            let acted = self.act(&acting, t, &device)?;
            let (actions, log_probs) = self.sample(&acted.mean, &acted.log_std);
            self.log_std = [acted.log_std[0], acted.log_std[1]];
            let values = acted.values;
            let commands = self.commands(&actions);
            self.record_motion(&actions, &commands);
            let outcomes = self.envs.step(&commands, pool)?;
            let rewards: Vec<f32> = outcomes.iter().map(|o| o.reward as f32).collect();
            let dones: Vec<bool> = outcomes.iter().map(|o| o.done).collect();
            let ends: Vec<Option<Outcome>> = outcomes.iter().map(|o| o.done.then_some(o.info.outcome)).collect();
            for (running, outcome) in self.running_terms.iter_mut().zip(outcomes) {
                running.add(&outcome.reward_terms);
            }
            let learned = self.learned_rewards(&acting, &rewards, &device)?;
            let record = StepRecord {
                actions: &actions,
                log_probs: &log_probs,
                values: &values,
                rewards: &learned,
                dones: &dones,
            };
            self.rollout.record(t, &record)?;
            self.finish_episodes(&rewards, &ends);
        }
        // The bootstrap: the value of the current observations from the current state,
        // which the next rollout's step 0 recomputes (the state is not advanced here).
        let last = self.features_of(self.envs.outcomes().iter().map(|outcome| &outcome.observation))?;
        Ok(self.forward(&acting, &last, &device).values)
    }

    /// The rewards PPO learns from: the env's, with `gamma * V(s_T)` added where the time
    /// limit cut an episode and `ppo.time_limit` is `bootstrap` (the GRU state is the one
    /// after the step's action, before the episode's end zeroes it).
    fn learned_rewards(&self, net: &PolicyNet, rewards: &[f32], device: &Device) -> Result<Vec<f32>, TrainError> {
        let timed_out = self.envs.timed_out();
        if self.config.ppo.time_limit == TimeLimit::Terminal || timed_out.iter().all(Option::is_none) {
            return Ok(rewards.to_vec());
        }
        let observations = self.envs.outcomes().iter().zip(timed_out);
        let cut = self.features_of(observations.map(|(outcome, cut)| cut.as_ref().unwrap_or(&outcome.observation)))?;
        let values = self.forward(net, &cut, device).values;
        let cut: Vec<bool> = timed_out.iter().map(Option::is_some).collect();
        Ok(bootstrap_timeouts(rewards, &cut, &values, self.config.ppo.gamma as f32))
    }

    /// One observation per environment as a batch of features.
    fn features_of<'a>(&self, observations: impl Iterator<Item = &'a Observation>) -> Result<FeatureBatch, TrainError> {
        let mut batch = FeatureBatch::new(self.rollout.features(0)?.layout(), self.config.ppo.n_envs);
        for (e, observation) in observations.enumerate() {
            batch.set(e, observation)?;
        }
        Ok(batch)
    }

    /// Writes the current observations into step `t`'s features.
    fn observe(&mut self, t: usize) -> Result<(), TrainError> {
        let features = self.rollout.features_mut(t)?;
        for (e, outcome) in self.envs.outcomes().iter().enumerate() {
            features.set(e, &outcome.observation)?;
        }
        Ok(())
    }

    /// The acting network on step `t`'s features; advances the GRU state.
    fn act(&mut self, net: &PolicyNet, t: usize, device: &Device) -> Result<Acted, TrainError> {
        let acted = self.forward(net, self.rollout.features(t)?, device);
        self.hidden.clone_from(&acted.hidden);
        Ok(acted)
    }

    /// One network step from the stored GRU state on `features` (`n_envs` rows), read back.
    fn forward(&self, net: &PolicyNet, features: &FeatureBatch, device: &Device) -> Acted {
        let n = self.config.ppo.n_envs;
        let input = SequenceInput::new(features, 1, n, device);
        let hidden = Tensor::<2>::from_data(TensorData::new(self.hidden.clone(), [n, net.config.gru_hidden]), device);
        let reset = Tensor::<2>::zeros([1, n], device);
        let (mean, log_std, value, hidden) =
            net.forward_sequence(input.robot, input.entities, input.mask, input.pair_mask, hidden, reset);
        Acted { mean: to_host(mean), log_std: to_host(log_std), values: to_host(value), hidden: to_host(hidden) }
    }

    /// Gaussian samples (unclipped) and their log-probs, `[n_envs * 2]` and `[n_envs]`.
    fn sample(&mut self, mean: &[f32], log_std: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let log_std = [f64::from(log_std[0]), f64::from(log_std[1])];
        let mut actions = Vec::with_capacity(mean.len());
        let mut log_probs = Vec::with_capacity(mean.len() / ACTION_DIM);
        for m in mean.chunks_exact(ACTION_DIM) {
            let m = [f64::from(m[0]), f64::from(m[1])];
            let action = sample_f64(&m, &log_std, &standard_normal_pair(&mut self.noise));
            actions.extend(action.iter().map(|&a| a as f32));
            // The log-prob of the stored (f32) action, as the update recomputes it.
            let stored = [f64::from(action[0] as f32), f64::from(action[1] as f32)];
            log_probs.push(log_prob_f64(&stored, &m, &log_std) as f32);
        }
        (actions, log_probs)
    }

    /// The velocity commands: each action with its norm clipped to the robot's v_max.
    fn commands(&self, actions: &[f32]) -> Vec<Vec2> {
        let v_max = self.config.env.scenario.robot_v_max;
        actions
            .chunks_exact(ACTION_DIM)
            .map(|a| clip_norm(Vec2::new(f64::from(a[0]), f64::from(a[1])), v_max))
            .collect()
    }

    /// Adds the step's action norms (unclipped) and commanded speeds to the rollout's sums.
    fn record_motion(&mut self, actions: &[f32], commands: &[Vec2]) {
        for (action, command) in actions.chunks_exact(ACTION_DIM).zip(commands) {
            self.motion.action_norm += f64::from(action[0]).hypot(f64::from(action[1]));
            self.motion.speed += command.length();
            self.motion.steps += 1;
        }
    }

    /// Adds the step's rewards to the running returns, closes finished episodes and
    /// zeroes their GRU state.
    fn finish_episodes(&mut self, rewards: &[f32], ends: &[Option<Outcome>]) {
        let h = self.config.policy.gru_hidden;
        for (e, (&reward, end)) in rewards.iter().zip(ends).enumerate() {
            self.running_returns[e] += f64::from(reward);
            if let Some(outcome) = *end {
                if self.recent.len() == RECENT_EPISODES {
                    self.recent.pop_front();
                }
                let terms = std::mem::take(&mut self.running_terms[e]);
                self.recent.push_back(EpisodeEnd { ret: self.running_returns[e], outcome, terms });
                self.running_returns[e] = 0.0;
                self.episodes += 1;
                self.hidden[e * h..][..h].fill(0.0);
            }
        }
    }

    fn report(
        &self,
        stats: UpdateStats,
        steps_per_second: f64,
        rollout_seconds: f64,
        update_seconds: f64,
    ) -> UpdateReport {
        let n = self.recent.len() as f64;
        // The rates of nav.eval's metrics (CR counts humans and obstacles), as fractions; NaN before the first episode.
        let outcomes: Vec<Outcome> = self.recent.iter().map(|end| end.outcome).collect();
        let share = |rate_pct: fn(&[Outcome]) -> f64| match outcomes.is_empty() {
            true => f64::NAN,
            false => rate_pct(&outcomes) / 100.0,
        };
        UpdateReport {
            update: self.updates,
            env_steps: self.env_steps,
            episodes: self.episodes,
            mean_return: self.recent.iter().map(|end| end.ret).sum::<f64>() / n,
            reward_terms: match self.recent.is_empty() {
                true => None,
                false => Some(RewardTerms::mean(self.recent.iter().map(|end| &end.terms))),
            },
            sigma: self.log_std.iter().map(|&l| f64::from(l).exp()).sum::<f64>() / ACTION_DIM as f64,
            mean_action_norm: Motion::mean(self.motion.action_norm, self.motion.steps),
            mean_speed: Motion::mean(self.motion.speed, self.motion.steps),
            success_rate: share(success_rate_pct),
            collision_rate: share(collision_rate_pct),
            timeout_rate: share(timeout_rate_pct),
            stats,
            lr: self.config.ppo.lr_at(self.updates.saturating_sub(1), self.config.updates()),
            steps_per_second,
            rollout_seconds,
            update_seconds,
        }
    }
}

/// `rewards` (one step, `[n_envs]`) with `gamma * values[e]` added where `timed_out[e]`:
/// GAE then treats the end as terminal, so a truncated episode's last step is worth
/// its reward plus the discounted value of the state the time limit cut.
pub fn bootstrap_timeouts(rewards: &[f32], timed_out: &[bool], values: &[f32], gamma: f32) -> Vec<f32> {
    rewards.iter().zip(timed_out).zip(values).map(|((&r, &cut), &v)| if cut { r + gamma * v } else { r }).collect()
}

/// Trains a fresh network with a built-in forecaster for `config.train.total_env_steps` (rounded up to whole updates),
/// calling `on_update` after every update; it may stop the run by returning `Break`.
pub fn train(
    config: &NavTrainConfig,
    seed: u64,
    pool: &rayon::ThreadPool,
    on_update: impl FnMut(&UpdateReport) -> ControlFlow<()>,
) -> Result<TrainReport, TrainError> {
    let forecaster = config.forecast.builtin().ok_or_else(|| {
        ConfigError::field("forecast", "a learned forecaster is built by the nav.train kind, not here")
    })?;
    let mut trainer = Trainer::new(config.clone(), seed, forecaster, pool)?;
    run(&mut trainer, pool, on_update)
}

/// Runs `trainer` until its config's budget is spent or `on_update` breaks.
pub fn run(
    trainer: &mut Trainer,
    pool: &rayon::ThreadPool,
    mut on_update: impl FnMut(&UpdateReport) -> ControlFlow<()>,
) -> Result<TrainReport, TrainError> {
    let mut updates = Vec::new();
    while trainer.updates() < trainer.config.updates() {
        let report = trainer.iterate(pool)?;
        updates.push(report);
        if on_update(&report).is_break() {
            return Ok(TrainReport { updates, stopped_early: true });
        }
    }
    Ok(TrainReport { updates, stopped_early: false })
}

/// Two independent standard normal draws (Box-Muller).
fn standard_normal_pair(rng: &mut ChaCha8Rng) -> [f64; 2] {
    // 1 - U in (0, 1], so the logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    let r = (-2.0 * u1.ln()).sqrt();
    let angle = std::f64::consts::TAU * u2;
    [r * angle.cos(), r * angle.sin()]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::nav::config::TrainSchedule;
    use crate::nav::network::PolicyConfig;
    use crate::nav::ppo::{LrSchedule, PpoConfig};
    use crate::sim::env::EnvConfig;

    /// A tiny network for fast tests (the learning test's choice too): width 16, 2 heads,
    /// GRU 16, one tanh layer of 32 per head.
    pub(crate) fn tiny_policy() -> PolicyConfig {
        PolicyConfig {
            entity_hidden: 16,
            attention_width: 16,
            attention_heads: 2,
            entity_width: 16,
            robot_width: 16,
            robot_attention_width: 16,
            gru_hidden: 16,
            head_width: 32,
            head_layers: 1,
            log_std_init: 0.0,
            entity_features: crate::nav::features::EntityFeatures::Offsets,
            mean_bound: None,
        }
    }

    /// No humans, no obstacles, a 6 m square, goals at least 3 m away, 15 s episodes.
    pub(crate) fn easy_env() -> EnvConfig {
        let mut env = EnvConfig::default();
        env.scenario.n_groups = 0;
        env.scenario.obstacles_min = 0;
        env.scenario.obstacles_max = 0;
        env.scenario.square_size = 6.0;
        env.scenario.robot_min_travel = 3.0;
        env.time_limit = 15.0;
        env
    }

    /// The constant-velocity forecaster.
    pub(crate) fn cv() -> Arc<dyn Forecaster> {
        Arc::new(crate::sim::forecast::ConstantVelocity)
    }

    fn pool() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool")
    }

    /// The stats of a report without its timings.
    fn untimed(report: &UpdateReport) -> UpdateReport {
        UpdateReport { steps_per_second: 0.0, rollout_seconds: 0.0, update_seconds: 0.0, ..*report }
    }

    #[test]
    fn the_same_seed_gives_the_same_updates() {
        let config = NavTrainConfig {
            env: EnvConfig::default(),
            policy: tiny_policy(),
            ppo: PpoConfig { n_envs: 4, n_steps: 8, epochs: 2, ..PpoConfig::default() },
            train: TrainSchedule { total_env_steps: 2 * 32, ..TrainSchedule::default() },
            ..NavTrainConfig::default()
        };
        let device = crate::tensor::device::training_device();
        let net = PolicyNet::new(&config.policy, &device);
        let pool = pool();
        let run_once = |seed: u64| {
            let mut trainer =
                Trainer::with_net(config.clone(), seed, net.clone(), device.clone(), cv()).expect("valid");
            let report = run(&mut trainer, &pool, |_| ControlFlow::Continue(())).expect("trains");
            report.updates.iter().map(untimed).collect::<Vec<_>>()
        };
        let first = run_once(5);
        assert_eq!(first.len(), 2);
        assert!(first.iter().all(|r| r.stats.grad_norm.is_finite() && 0.0 < r.stats.grad_norm), "{first:?}");
        // Bit-identical, NaN rates (no episode finished yet) included: compare as text.
        assert_eq!(format!("{first:?}"), format!("{:?}", run_once(5)));
        assert_ne!(format!("{first:?}"), format!("{:?}", run_once(6)), "the seed is ignored");
    }

    #[test]
    fn each_update_steps_with_its_scheduled_learning_rate() {
        let ppo = PpoConfig {
            n_envs: 4,
            n_steps: 8,
            epochs: 1,
            lr: 3e-4,
            lr_schedule: LrSchedule::Linear,
            ..PpoConfig::default()
        };
        let train = TrainSchedule { total_env_steps: 3 * 32, ..TrainSchedule::default() };
        let config =
            NavTrainConfig { policy: tiny_policy(), ppo, train, warm_start: None, ..NavTrainConfig::default() };
        let mut trainer = Trainer::new(config, 1, cv(), &pool()).expect("valid");
        let report = run(&mut trainer, &pool(), |_| ControlFlow::Continue(())).expect("trains");
        let rates: Vec<f64> = report.updates.iter().map(|update| update.lr).collect();
        for (rate, expected) in rates.iter().zip([3e-4, 2e-4, 1e-4]) {
            assert!((rate - expected).abs() < 1e-12, "{rates:?}");
        }
    }

    /// The update's replay of a stored rollout (whole sequences from the stored initial GRU
    /// state, zeroed after each episode end) gives back the acting network's values and
    /// log-probs: the update optimises the policy that acted. The second rollout of 45
    /// steps starts inside episodes (a nonzero GRU state) and sees them end (15 s = 60
    /// steps at most), so the stored state and the resets are both exercised.
    /// Equal up to f32 rounding: acting runs one step at a time and the log-prob in f64.
    /// A trainer of the tiny network in the easy scene after one update (so its GRU state
    /// is nonzero), with a second rollout collected and its advantages computed.
    fn collected(n_envs: usize, n_steps: usize, seed: u64) -> (Trainer, rayon::ThreadPool) {
        let config = NavTrainConfig {
            env: easy_env(),
            policy: tiny_policy(),
            ppo: PpoConfig { n_envs, n_steps, ..PpoConfig::default() },
            ..NavTrainConfig::default()
        };
        let device = crate::tensor::device::training_device();
        let net = PolicyNet::new(&config.policy, &device);
        let mut trainer = Trainer::with_net(config, seed, net, device, cv()).expect("valid");
        let pool = pool();
        trainer.iterate(&pool).expect("iterates");
        let bootstrap = trainer.collect(&pool).expect("collects");
        trainer.rollout.compute_advantages(&trainer.gae, &bootstrap, true).expect("advantages");
        (trainer, pool)
    }

    #[test]
    fn replaying_a_stored_rollout_reproduces_its_log_probs_and_values() {
        let (trainer, _) = collected(4, 45, 3);
        assert!(trainer.rollout.dones().iter().any(|&d| d), "no episode ended inside the rollout");
        assert!(trainer.rollout.initial_hidden().iter().any(|&h| h != 0.0));
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let batch = trainer.rollout.minibatches(1, &mut rng).expect("one minibatch").remove(0);
        let net = trainer.net().valid();
        let device = Device::flex();
        let (steps, m) = (45, 4);
        let input = SequenceInput::new(&batch.features, steps, m, &device);
        let hidden = Tensor::<2>::from_data(TensorData::new(batch.initial_hidden.clone(), [m, 16]), &device);
        let reset: Vec<f32> = batch.reset_before.iter().map(|&r| f32::from(u8::from(r))).collect();
        let reset = Tensor::<2>::from_data(TensorData::new(reset, [steps, m]), &device);
        let (mean, log_std, value, _) =
            net.forward_sequence(input.robot, input.entities, input.mask, input.pair_mask, hidden, reset);
        let actions = Tensor::<2>::from_data(TensorData::new(batch.actions.clone(), [steps * m, 2]), &device);
        let log_probs = to_host(super::super::distribution::log_prob(actions, mean.reshape([steps * m, 2]), log_std));
        let values = to_host(value);
        let worst =
            |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0.0, f32::max);
        assert!(worst(&values, &batch.old_values) < 1e-5, "values differ by {}", worst(&values, &batch.old_values));
        let lp = worst(&log_probs, &batch.old_log_probs);
        assert!(lp < 1e-5, "log-probs differ by {lp}");
        // Without the resets the replay is another policy's: the test can fail.
        let input = SequenceInput::new(&batch.features, steps, m, &device);
        let hidden = Tensor::<2>::from_data(TensorData::new(batch.initial_hidden.clone(), [m, 16]), &device);
        let (_, _, value, _) = net.forward_sequence(
            input.robot,
            input.entities,
            input.mask,
            input.pair_mask,
            hidden,
            Tensor::<2>::zeros([steps, m], &device),
        );
        assert!(1e-3 < worst(&to_host(value), &batch.old_values), "the resets change nothing");
    }

    /// Every parameter's gradient, flattened in field order.
    fn flat_gradients(net: &PolicyNet, grads: &burn::optim::GradientsParams) -> Vec<Vec<f32>> {
        struct Collect<'a>(&'a burn::optim::GradientsParams, Vec<Vec<f32>>);
        impl burn::module::ModuleVisitor for Collect<'_> {
            fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
                let grad = self.0.get::<D>(param.id).expect("every parameter has a gradient");
                self.1.push(grad.into_data().try_to_vec().expect("f32"));
            }
        }
        let mut collect = Collect(grads, Vec::new());
        net.visit(&mut collect);
        collect.1
    }

    /// Differentiating a minibatch in parts side by side (each part's mean loss scaled by
    /// its share of the samples) is differentiating it whole: the same loss terms and
    /// gradients up to f32 rounding, for an even and an uneven cut.
    #[test]
    fn a_minibatch_differentiated_in_parts_has_the_whole_minibatchs_gradient() {
        let (trainer, pool) = collected(6, 20, 4);
        let (loss, device) = (trainer.config.ppo.loss(), crate::tensor::device::training_device());
        let gradients = |parts: usize| {
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let cut = trainer.rollout.minibatch_parts(1, parts, &mut rng).expect("parts").remove(0);
            assert_eq!(cut.len(), parts);
            let (grads, stats) = pool.install(|| {
                super::super::ppo::minibatch_gradients(trainer.net(), &cut, 20, &loss, &device).expect("finite")
            });
            (flat_gradients(trainer.net(), &grads), stats)
        };
        let (whole, whole_stats) = gradients(1);
        let scale = whole.iter().flatten().fold(0.0f32, |m, g| m.max(g.abs()));
        assert!(0.0 < scale, "a zero gradient compares nothing");
        for parts in [2, 4] {
            let (split, stats) = gradients(parts);
            let worst =
                whole.iter().flatten().zip(split.iter().flatten()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(worst <= 1e-5 * scale, "{parts} parts: gradients differ by {worst} (largest {scale})");
            for (a, b) in [
                (whole_stats.total, stats.total),
                (whole_stats.policy, stats.policy),
                (whole_stats.value, stats.value),
                (whole_stats.approx_kl, stats.approx_kl),
                (whole_stats.clip_fraction, stats.clip_fraction),
            ] {
                assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()), "{parts} parts: {whole_stats:?} against {stats:?}");
            }
        }
    }

    /// Each update's reward-term means add up to its mean return, since the terms are the
    /// reward; the robot's logged motion is what the env was sent.
    #[test]
    fn logged_reward_terms_sum_to_the_mean_return() {
        for time_limit in [TimeLimit::Terminal, TimeLimit::Bootstrap] {
            logged_reward_terms_sum_to_the_mean_return_with(time_limit);
        }
    }

    /// The bootstrap of a timeout is in what PPO learns from, never in the reported returns.
    fn logged_reward_terms_sum_to_the_mean_return_with(time_limit: TimeLimit) {
        let config = NavTrainConfig {
            env: EnvConfig::default(),
            policy: tiny_policy(),
            ppo: PpoConfig { n_envs: 8, n_steps: 30, epochs: 1, time_limit, ..PpoConfig::default() },
            // 240 steps per environment: 60 s, past the 50 s time limit.
            train: TrainSchedule { total_env_steps: 8 * 240, ..TrainSchedule::default() },
            warm_start: None,
            ..NavTrainConfig::default()
        };
        let report = train(&config, 3, &pool(), |_| ControlFlow::Continue(())).expect("trains");
        let mut checked = 0;
        for update in &report.updates {
            let Some(terms) = update.reward_terms else { continue };
            let sum: f64 = terms.reported().iter().map(|(_, mean)| mean).sum();
            assert!((sum - update.mean_return).abs() < 1e-4 * (1.0 + update.mean_return.abs()), "{update:?}");
            checked += 1;
        }
        assert!(0 < checked, "no episode finished");
        // Episodes timed out, so a bootstrapping run took its path.
        assert!(report.updates.iter().any(|u| 0.0 < u.timeout_rate), "{time_limit:?}: no timeout");
        let last = report.updates.last().and_then(|u| u.reward_terms).expect("episodes finished");
        assert!(last.goal != 0.0 && last.terminal() != 0.0, "{last:?}");
        let v_max = config.env.scenario.robot_v_max;
        for update in &report.updates {
            assert!(0.0 < update.sigma && update.mean_speed <= v_max + 1e-9, "{update:?}");
            assert!(update.mean_speed <= update.mean_action_norm + 1e-9, "{update:?}");
        }
    }

    /// A timeout is a truncation: its step's target takes the discounted value of the
    /// state the limit cut, where a terminal end takes none (hand-computed GAE).
    #[test]
    fn a_truncated_episode_bootstraps_from_the_value_of_its_last_state() {
        // One environment, three steps; the episode times out after step 1 and a new one runs at step 2.
        let (gamma, lambda) = (0.9f32, 0.8f32);
        let (rewards, values, dones) = ([1.0f32, 2.0, 0.5], [0.5f32, 1.5, 0.2], [false, true, false]);
        let (value_of_cut_state, bootstrap) = (3.0f32, [0.7f32]);
        let learned: Vec<f32> = (0..3)
            .flat_map(|t| bootstrap_timeouts(&rewards[t..=t], &dones[t..=t], &[value_of_cut_state], gamma))
            .collect();
        use crate::nav::gae::GaeInput;
        let gae = Gae::new(gamma, lambda).expect("coefficients");
        let advantages_of = |rewards: &[f32]| {
            let (mut advantages, mut returns) = (vec![0.0; 3], vec![0.0; 3]);
            let input = GaeInput { n_envs: 1, rewards, values: &values, dones: &dones, bootstrap: &bootstrap };
            gae.compute(&input, &mut advantages, &mut returns).expect("shapes");
            advantages
        };
        // Step 2: 0.5 + 0.9 * 0.7 - 0.2; step 1: 2 + 0.9 * 3 - 1.5 (nothing flows back
        // across the end); step 0: 1 + 0.9 * 1.5 - 0.5 + 0.9 * 0.8 * 3.2.
        let truncated = advantages_of(&learned);
        for (actual, expected) in truncated.iter().zip([4.154f32, 3.2, 0.93]) {
            assert!((actual - expected).abs() < 1e-5, "{truncated:?}");
        }
        // Terminal: step 1 is 2 - 1.5, and step 0 1.85 + 0.72 * 0.5.
        let terminal = advantages_of(&rewards);
        for (actual, expected) in terminal.iter().zip([2.21f32, 0.5, 0.93]) {
            assert!((actual - expected).abs() < 1e-5, "{terminal:?}");
        }
    }

    #[test]
    fn actions_are_clipped_to_v_max_and_noise_is_standard() {
        let clipped = clip_norm(Vec2::new(3.0, 4.0), 1.0);
        assert!((clipped - Vec2::new(0.6, 0.8)).length() < 1e-12, "{clipped:?}");
        assert_eq!(clip_norm(Vec2::new(0.3, 0.4), 1.0), Vec2::new(0.3, 0.4));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let draws: Vec<f64> = (0..20_000).flat_map(|_| standard_normal_pair(&mut rng)).collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / draws.len() as f64;
        assert!(mean.abs() < 0.02 && (var - 1.0).abs() < 0.03, "mean {mean} var {var}");
    }

    #[test]
    fn config_validation_names_the_section() {
        assert!(NavTrainConfig::default().validate().is_ok());
        let mut config = NavTrainConfig::default();
        config.ppo.minibatches = 3;
        assert_eq!(config.validate().expect_err("invalid").field.as_deref(), Some("ppo.minibatches"));
        let mut config = NavTrainConfig::default();
        config.train.total_env_steps = 0;
        assert_eq!(config.validate().expect_err("invalid").field.as_deref(), Some("train.total_env_steps"));
        assert_eq!(NavTrainConfig::default().updates(), 2_000_000_u64.div_ceil(480));
    }

    /// The learning test: on the easy task (no humans, no obstacles, a 6 m
    /// square), PPO must lift the success rate of the last 100 episodes from its initial
    /// level (a random walk, well below 50 %) to at least 80 % within 100 updates of
    /// 8 envs x 30 steps. Choices for speed on 2 cores: the tiny network above, lr 1e-3
    /// (CrowdNav++'s 4e-5 is for the real crowd and 2e7 steps), 4 epochs.
    #[test]
    fn ppo_learns_to_reach_the_goal_without_humans() {
        let config = NavTrainConfig {
            env: easy_env(),
            policy: tiny_policy(),
            ppo: PpoConfig { n_envs: 8, n_steps: 30, epochs: 4, lr: 1e-3, ..PpoConfig::default() },
            train: TrainSchedule { total_env_steps: 100 * 240, ..TrainSchedule::default() },
            // PPO alone, from a random network: a warm start would begin near the goal.
            warm_start: None,
            ..NavTrainConfig::default()
        };
        let pool = pool();
        let started = Instant::now();
        let mut first_success = None;
        let report = train(&config, 11, &pool, |report| {
            eprintln!(
                "update {:3} episodes {:4} SR {:.2} CR {:.2} TR {:.2} return {:7.2} kl {:.4} ev {:.2} steps/s {:.0}",
                report.update,
                report.episodes,
                report.success_rate,
                report.collision_rate,
                report.timeout_rate,
                report.mean_return,
                report.stats.approx_kl,
                report.stats.explained_variance,
                report.steps_per_second
            );
            if first_success.is_none() && 20 <= report.episodes {
                first_success = Some(report.success_rate);
            }
            match RECENT_EPISODES as u64 <= report.episodes && 0.8 <= report.success_rate {
                true => ControlFlow::Break(()),
                false => ControlFlow::Continue(()),
            }
        })
        .expect("trains");
        eprintln!("learning test: {} updates in {:.1} s", report.updates.len(), started.elapsed().as_secs_f64());
        let initial = first_success.expect("episodes finish");
        assert!(initial < 0.5, "the initial policy already succeeds {initial}: the test cannot fail");
        assert!(
            report.stopped_early,
            "success rate {:?} after the budget",
            report.updates.last().map(|r| r.success_rate)
        );
    }
}
