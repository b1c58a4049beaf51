//! Recurrent PPO's update: epochs of minibatches of whole environment sequences, the clipped loss, a global gradient-norm clip and Adam.
//! Section V trains the navigator with PPO as CrowdNav++ does; these are its conventions (RL.md), said where CleanRL differs.
//!
//! One [`Ppo::update`] on a [`RolloutBuffer`] whose advantages are computed:
//! for each of `epochs` epochs, the environments are shuffled (the update's own seeded
//! stream) and cut into `minibatches` groups; each group's `n_steps` sequences are replayed
//! with [`PolicyNet::forward_sequence`] from the GRU state stored at rollout step 0, with
//! the state zeroed before every step that follows an episode end; [`ppo_loss`] is
//! differentiated ([`PARALLEL_PARTS`] groups of the minibatch's sequences side by side,
//! their gradients summed: [`minibatch_gradients`]), the gradient is scaled so that its
//! norm over ALL parameters together is
//! at most `max_grad_norm` (torch's `clip_grad_norm_`, as CrowdNav++ and CleanRL; burn's
//! `GradientClipping::Norm` clips each parameter's tensor on its own, which is not the
//! same, so it is not used), and Adam steps.
//!
//! Conventions (CrowdNav++'s, where CleanRL differs): advantages are normalised once over
//! the whole `n_steps x n_envs` batch ([`RolloutBuffer::compute_advantages`] with `normalize`,
//! called by the trainer), not per minibatch; no observation or reward normalisation; no
//! learning-rate annealing (`lr_schedule: linear` is ours); timeouts are terminal. The diagnostics (approx_kl, clip
//! fraction, explained variance) are CleanRL's.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::tensor::{Bool, Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::distribution::{entropy, log_prob};
use super::features::FeatureBatch;
use super::loss::{PpoInputs, PpoLoss, PpoLossConfig, PpoStats, ppo_loss};
use super::network::PolicyNet;
use super::rollout::{ACTION_DIM, Minibatch, RolloutBuffer, RolloutError};
use crate::job::ConfigError;
use crate::tensor::checkpoint::{self, CheckpointError};
use crate::tensor::grads::clip_global_norm;

/// Why an update failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PpoError {
    /// The config is invalid.
    #[error("invalid ppo config: {0}")]
    Config(#[from] ConfigError),
    /// The rollout could not be cut into minibatches.
    #[error(transparent)]
    RolloutBuffer(#[from] RolloutError),
    /// The rollout's sizes are not the config's.
    #[error("the rollout has {got_envs} envs x {got_steps} steps, the ppo config {n_envs} x {n_steps}")]
    Sizes {
        /// The rollout's environments.
        got_envs: usize,
        /// The rollout's steps.
        got_steps: usize,
        /// The config's environments.
        n_envs: usize,
        /// The config's steps.
        n_steps: usize,
    },
    /// A loss or gradient norm was not finite.
    #[error("the update diverged: {0}")]
    Diverged(String),
}

/// PPO's hyperparameters (defaults: CrowdNav++'s, RL.md, except the learning rate and
/// the time limit, chosen on validation cases: README "PPO conventions").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Environments stepped together per rollout (16).
    pub n_envs: usize,
    /// Steps per environment per rollout (30).
    pub n_steps: usize,
    /// Passes over the rollout per update (5).
    pub epochs: usize,
    /// Minibatches per epoch, each of `n_envs / minibatches` whole sequences; must divide
    /// `n_envs` (2).
    pub minibatches: usize,
    /// Adam's learning rate, at the first update (1e-4; CrowdNav++: 4e-5, which barely
    /// moves the policy in 2e6 env steps).
    pub lr: f64,
    /// How the learning rate moves over the run (`linear`; CrowdNav++: `constant`).
    pub lr_schedule: LrSchedule,
    /// Adam's epsilon (1e-5; burn's default is 1e-8).
    pub adam_eps: f64,
    /// Discount (0.99).
    pub gamma: f64,
    /// GAE's lambda (0.95).
    pub lambda: f64,
    /// Clip range of the probability ratio (0.2).
    pub clip: f64,
    /// Clip range of the value around the rollout's value (0.2); `null` for none.
    pub value_clip: Option<f64>,
    /// Weight of the value loss (0.5).
    pub value_coef: f64,
    /// Weight of the entropy bonus (0).
    pub entropy_coef: f64,
    /// Largest global gradient norm over all parameters (0.5).
    pub max_grad_norm: f64,
    /// How an episode cut by the time limit enters GAE (`bootstrap`; CrowdNav++: `terminal`).
    pub time_limit: TimeLimit,
}

/// How the learning rate moves over a run's updates.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// `lr` at every update (CrowdNav++).
    Constant,
    /// From `lr` at the first update linearly down towards 0 after the last (CleanRL's
    /// `anneal_lr`, ours and the default): late updates only refine what the policy
    /// reached (validation SR 89.0 % against 74.0 % at 2e6 env steps, BENCHMARKS stage 11).
    #[default]
    Linear,
}

/// How an episode cut by the time limit enters GAE.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeLimit {
    /// As any other end: the state after it is worth 0 (CrowdNav++, whose
    /// `use_proper_time_limits` is off). The robot sees no clock, so the same state is
    /// worth its future in one episode and 0 in another.
    Terminal,
    /// A truncation: the timeout step's reward gains `gamma * V(s_T)`, the value of the
    /// state the limit cut (baselines' `use_proper_time_limits`, SB3's timeout bootstrap).
    #[default]
    Bootstrap,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            n_envs: 16,
            n_steps: 30,
            epochs: 5,
            minibatches: 2,
            lr: 1e-4,
            lr_schedule: LrSchedule::Linear,
            adam_eps: 1e-5,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            value_clip: Some(0.2),
            value_coef: 0.5,
            entropy_coef: 0.0,
            max_grad_norm: 0.5,
            time_limit: TimeLimit::Bootstrap,
        }
    }
}

impl PpoConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value, max) in [
            ("n_envs", self.n_envs, 4096),
            ("n_steps", self.n_steps, 100_000),
            ("epochs", self.epochs, 1000),
            ("minibatches", self.minibatches, 4096),
        ] {
            if value == 0 || max < value {
                return Err(ConfigError::field(name, format!("must be in [1, {max}]")));
            }
        }
        if !self.n_envs.is_multiple_of(self.minibatches) {
            return Err(ConfigError::field("minibatches", "must divide n_envs"));
        }
        ConfigError::check_positive("lr", self.lr, 1.0)?;
        ConfigError::check_positive("adam_eps", self.adam_eps, 1.0)?;
        ConfigError::check_positive("max_grad_norm", self.max_grad_norm, 1e6)?;
        for (name, value) in [("gamma", self.gamma), ("lambda", self.lambda)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(ConfigError::field(name, "must be in [0, 1]"));
            }
        }
        self.loss().validate()
    }

    /// The learning rate of 0-based update `update` of `updates`: CleanRL's
    /// `lr * (1 - update / updates)` for `linear`.
    pub fn lr_at(&self, update: u64, updates: u64) -> f64 {
        match self.lr_schedule {
            LrSchedule::Constant => self.lr,
            LrSchedule::Linear => self.lr * (1.0 - update.min(updates) as f64 / updates.max(1) as f64),
        }
    }

    /// The loss's part of the config.
    pub fn loss(&self) -> PpoLossConfig {
        PpoLossConfig {
            clip: self.clip,
            value_clip: self.value_clip,
            value_coef: self.value_coef,
            entropy_coef: self.entropy_coef,
        }
    }
}

/// What one update did, averaged over its `epochs x minibatches` steps (explained
/// variance: over the whole rollout, before the update).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct UpdateStats {
    /// The clipped surrogate loss.
    pub policy_loss: f64,
    /// The (clipped) value loss, with its factor 0.5.
    pub value_loss: f64,
    /// The policy's entropy.
    pub entropy: f64,
    /// CleanRL's `mean((ratio - 1) - log ratio)`.
    pub approx_kl: f64,
    /// Share of samples with `|ratio - 1| > clip`.
    pub clip_fraction: f64,
    /// `1 - Var(returns - values) / Var(returns)` of the rollout's values.
    pub explained_variance: f64,
    /// The global gradient norm before clipping.
    pub grad_norm: f64,
}

impl UpdateStats {
    fn add(&mut self, other: &Self, weight: f64) {
        self.policy_loss += weight * other.policy_loss;
        self.value_loss += weight * other.value_loss;
        self.entropy += weight * other.entropy;
        self.approx_kl += weight * other.approx_kl;
        self.clip_fraction += weight * other.clip_fraction;
        self.grad_norm += weight * other.grad_norm;
    }
}

/// The learner: the network on the autodiff device, Adam, and the shuffling stream.
pub struct Ppo {
    config: PpoConfig,
    net: PolicyNet,
    optimizer: ModuleOptimizer,
    rng: ChaCha8Rng,
    device: Device,
}

impl Ppo {
    /// A learner for `net` (on an autodiff `device`), shuffling minibatches from `seed`.
    pub fn new(config: PpoConfig, net: PolicyNet, device: Device, seed: u64) -> Result<Self, PpoError> {
        config.validate()?;
        // The update's replicas must copy drawn parameters, not each draw their own.
        let net = crate::tensor::init::materialised(net);
        let optimizer = adam(&config);
        Ok(Self { config, net, optimizer, rng: ChaCha8Rng::seed_from_u64(seed), device })
    }

    /// The config.
    pub fn config(&self) -> &PpoConfig {
        &self.config
    }

    /// The network being trained (autodiff device; `.valid()` for acting).
    pub fn net(&self) -> &PolicyNet {
        &self.net
    }

    /// Adam and its state (for checkpoints).
    pub fn optimizer(&self) -> &ModuleOptimizer {
        &self.optimizer
    }

    /// Adam's state from a checkpoint's optimizer record.
    pub fn restore_optimizer(&mut self, record: Vec<u8>) -> Result<(), CheckpointError> {
        let fresh = std::mem::replace(&mut self.optimizer, adam(&self.config));
        self.optimizer = checkpoint::restore_optimizer::<PolicyNet>(fresh, record)?;
        Ok(())
    }

    /// Restarts the minibatch shuffling stream from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// One PPO update on `rollout` (its advantages computed, normalised if wanted).
    pub fn update(&mut self, rollout: &RolloutBuffer, lr: f64) -> Result<UpdateStats, PpoError> {
        let sizes = rollout.config();
        if (sizes.n_envs, sizes.n_steps) != (self.config.n_envs, self.config.n_steps) {
            return Err(PpoError::Sizes {
                got_envs: sizes.n_envs,
                got_steps: sizes.n_steps,
                n_envs: self.config.n_envs,
                n_steps: self.config.n_steps,
            });
        }
        let mut stats = UpdateStats::default();
        let weight = 1.0 / (self.config.epochs * self.config.minibatches) as f64;
        for _ in 0..self.config.epochs {
            for parts in rollout.minibatch_parts(self.config.minibatches, PARALLEL_PARTS, &mut self.rng)? {
                let step = self.step(&parts, sizes.n_steps, lr)?;
                stats.add(&step, weight);
            }
        }
        stats.explained_variance = explained_variance(rollout.values(), rollout.returns());
        Ok(stats)
    }

    /// One gradient step on one minibatch, given as its parts; its stats.
    fn step(&mut self, parts: &[Minibatch], steps: usize, lr: f64) -> Result<UpdateStats, PpoError> {
        let (grads, terms) = minibatch_gradients(&self.net, parts, steps, &self.config.loss(), &self.device)?;
        let max_norm = self.config.max_grad_norm;
        let (net, grad_norm) = clipped_step(self.net.clone(), &mut self.optimizer, grads, max_norm, lr)?;
        self.net = net;
        Ok(UpdateStats {
            policy_loss: terms.policy,
            value_loss: terms.value,
            entropy: terms.entropy,
            approx_kl: terms.approx_kl,
            clip_fraction: terms.clip_fraction,
            explained_variance: 0.0,
            grad_norm,
        })
    }
}

/// One optimizer step of `lr` on `grads` clipped to a global norm of `max_norm`; returns
/// the stepped network and the norm before the clip (`Diverged` if it is not finite).
pub(crate) fn clipped_step(
    net: PolicyNet,
    optimizer: &mut ModuleOptimizer,
    mut grads: GradientsParams,
    max_norm: f64,
    lr: f64,
) -> Result<(PolicyNet, f64), PpoError> {
    let grad_norm = clip_global_norm(&net, &mut grads, max_norm);
    if !grad_norm.is_finite() {
        return Err(PpoError::Diverged(format!("gradient norm {grad_norm}")));
    }
    Ok((optimizer.step(lr, net, grads), grad_norm))
}

/// Parts each minibatch is cut into (whole sequences), differentiated side by side on
/// the job's threads and their gradients summed: one sequence's replay is a chain of
/// small products that one thread runs alone. Fixed, not the thread count, so that a
/// seed gives the same update on any number of threads.
pub const PARALLEL_PARTS: usize = 2;

/// The gradient of the PPO loss of `net` on the minibatch made of `parts`, and the
/// loss's terms. Each part's loss (a mean over its samples) is scaled by its share of
/// the minibatch's samples, so the sums are the whole minibatch's mean loss and its
/// gradient.
pub fn minibatch_gradients(
    net: &PolicyNet,
    parts: &[Minibatch],
    steps: usize,
    loss: &PpoLossConfig,
    device: &Device,
) -> Result<(GradientsParams, PpoStats), PpoError> {
    let all = parts.iter().map(|part| part.envs.len()).sum::<usize>().max(1) as f64;
    let (grads, terms) = gradients_in_parts(
        net,
        parts,
        |part| part.envs.len() as f64 / all,
        |net, part| {
            let terms = part_loss(net, part, steps, loss, device);
            let stats = terms.stats();
            match stats.total.is_finite() {
                true => Ok((terms.total, stats)),
                false => Err(PpoError::Diverged(format!("loss {stats:?}"))),
            }
        },
    )?;
    let mut stats = PpoStats::default();
    for (part, share) in &terms {
        stats.add(part, *share);
    }
    Ok((grads, stats))
}

/// The gradient of `share(part) * loss(part)` summed over `parts`, differentiated side
/// by side on the caller's pool, with each part's loss output and share.
pub fn gradients_in_parts<P: Sync, S: Send>(
    net: &PolicyNet,
    parts: &[P],
    share: impl Fn(&P) -> f64 + Sync,
    loss: impl Fn(&PolicyNet, &P) -> Result<(Tensor<1>, S), PpoError> + Sync,
) -> Result<(GradientsParams, Vec<(S, f64)>), PpoError> {
    let differentiate = |net: &PolicyNet, part: &P| {
        let share = share(part);
        let (total, out) = loss(net, part)?;
        Ok((GradientsParams::from_grads(total.mul_scalar(share).backward(), net), out, share))
    };
    let results: Vec<Result<_, PpoError>> = match parts {
        [one] => vec![differentiate(net, one)],
        // Each part differentiates its own replica (the same ParamIds, so the gradients
        // add up on `net`): burn-autodiff 0.22 deadlocks when threads run backward on
        // graphs that share leaves (as `predict::train::train_step`).
        _ => parts.par_iter().map(|part| differentiate(&net.valid().train(), part)).collect(),
    };
    let mut accumulator = GradientsAccumulator::<PolicyNet>::new();
    let mut outputs = Vec::with_capacity(results.len());
    for result in results {
        let (grads, out, share) = result?;
        accumulator.accumulate(net, grads);
        outputs.push((out, share));
    }
    Ok((accumulator.grads(), outputs))
}

/// `net` replaying the `steps` steps of a minibatch part from its stored GRU state, the
/// state zeroed after each episode end: the Gaussian's mean `[rows, 2]`, its log-std
/// `[2]` and the value `[rows]`, row `t * m + j`.
pub(crate) fn replay(
    net: &PolicyNet,
    part: &Minibatch,
    steps: usize,
    device: &Device,
) -> (Tensor<2>, Tensor<1>, Tensor<1>) {
    let m = part.envs.len();
    let rows = steps * m;
    let input = SequenceInput::new(&part.features, steps, m, device);
    let hidden = tensor2(&part.initial_hidden, [m, net.config.gru_hidden], device);
    let reset: Vec<f32> = part.reset_before.iter().map(|&r| f32::from(u8::from(r))).collect();
    let reset = tensor2(&reset, [steps, m], device);
    let (mean, log_std, value, _) =
        net.forward_sequence(input.robot, input.entities, input.mask, input.pair_mask, hidden, reset);
    (mean.reshape([rows, ACTION_DIM]), log_std, value.reshape([rows]))
}

/// The PPO loss of `net` replaying one part of a minibatch from its stored state.
fn part_loss(net: &PolicyNet, part: &Minibatch, steps: usize, loss: &PpoLossConfig, device: &Device) -> PpoLoss {
    let rows = steps * part.envs.len();
    let (mean, log_std, value) = replay(net, part, steps, device);
    let actions = tensor2(&part.actions, [rows, ACTION_DIM], device);
    let inputs = PpoInputs {
        log_prob: log_prob(actions, mean, log_std.clone()),
        old_log_prob: tensor1(&part.old_log_probs, device),
        advantages: tensor1(&part.advantages, device),
        value,
        old_value: tensor1(&part.old_values, device),
        returns: tensor1(&part.returns, device),
        entropy: entropy(log_std),
    };
    ppo_loss(loss, inputs)
}

/// Adam with the config's epsilon (no per-parameter clipping: the update clips globally).
pub(crate) fn adam(config: &PpoConfig) -> ModuleOptimizer {
    AdamConfig::new().with_epsilon(config.adam_eps as f32).init()
}

/// A [`FeatureBatch`] of `steps * batch` rows (row `t * batch + j`) as the network's
/// time-major inputs.
pub struct SequenceInput {
    /// `[T, b, 7]`.
    pub robot: Tensor<3>,
    /// `[T, b, n, f]`.
    pub entities: Tensor<4>,
    /// `[T, b, n]`.
    pub mask: Tensor<3, Bool>,
    /// `[T, b, n, n]`.
    pub pair_mask: Tensor<4, Bool>,
}

impl SequenceInput {
    /// Tensors on `device` from `features` of `steps * batch` rows, with only the entity
    /// rows in use ([`FeatureBatch::used_entities`]): the absent rows after them are
    /// masked everywhere and would change no output, only cost.
    ///
    /// # Panics
    /// If `features.len() != steps * batch`.
    pub fn new(features: &FeatureBatch, steps: usize, batch: usize, device: &Device) -> Self {
        assert_eq!(features.len(), steps * batch, "one feature row per step and environment");
        let [rows, m, f] = features.entity_shape();
        let [_, r] = features.robot_shape();
        let n = features.used_entities();
        let entities = leading(features.entities(), rows, m * f, n * f);
        let mask = leading(features.mask(), rows, m, n);
        let pair_mask: Vec<bool> = features
            .pair_mask()
            .chunks(m)
            .enumerate()
            .filter(|(query, _)| query % m < n)
            .flat_map(|(_, keys)| keys[..n].iter().copied())
            .collect();
        Self {
            robot: Tensor::from_data(TensorData::new(features.robot().to_vec(), [steps, batch, r]), device),
            entities: Tensor::from_data(TensorData::new(entities, [steps, batch, n, f]), device),
            mask: Tensor::from_data(TensorData::new(mask, [steps, batch, n]), device),
            pair_mask: Tensor::from_data(TensorData::new(pair_mask, [steps, batch, n, n]), device),
        }
    }
}

/// The first `keep` values of each of `rows` chunks of `width`.
fn leading<T: Copy>(values: &[T], rows: usize, width: usize, keep: usize) -> Vec<T> {
    let mut out = Vec::with_capacity(rows * keep);
    for chunk in values.chunks(width) {
        out.extend_from_slice(&chunk[..keep]);
    }
    out
}

pub(crate) fn tensor1(values: &[f32], device: &Device) -> Tensor<1> {
    Tensor::from_data(TensorData::new(values.to_vec(), [values.len()]), device)
}

pub(crate) fn tensor2(values: &[f32], shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values.to_vec(), shape), device)
}

/// `1 - Var(returns - values) / Var(returns)` (CleanRL's explained variance): 1 for a
/// perfect critic, 0 for a constant one; NaN where the returns do not vary.
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let variance = |xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<f64> = xs.collect();
        let n = xs.len().max(1) as f64;
        let mean = xs.iter().sum::<f64>() / n;
        xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
    };
    let var_returns = variance(&mut returns.iter().map(|&r| f64::from(r)));
    let var_residual = variance(&mut values.iter().zip(returns).map(|(&v, &r)| f64::from(r) - f64::from(v)));
    match var_returns == 0.0 {
        true => f64::NAN,
        false => 1.0 - var_residual / var_returns,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_linear_schedule_falls_from_lr_by_equal_steps_and_the_constant_one_stays() {
        let linear = PpoConfig { lr: 1e-3, lr_schedule: LrSchedule::Linear, ..PpoConfig::default() };
        let rates: Vec<f64> = (0..4).map(|update| linear.lr_at(update, 4)).collect();
        for (rate, expected) in rates.iter().zip([1e-3, 0.75e-3, 0.5e-3, 0.25e-3]) {
            assert!((rate - expected).abs() < 1e-15, "{rates:?}");
        }
        let constant = PpoConfig { lr: 1e-3, lr_schedule: LrSchedule::Constant, ..PpoConfig::default() };
        assert!((0..4).all(|update| constant.lr_at(update, 4) == 1e-3));
        let canonical = serde_json::to_value(&constant).expect("serialises");
        assert_eq!(
            canonical["lr_schedule"], "constant",
            "a schedule that is not the default stays in canonical configs"
        );
        let parsed: PpoConfig =
            serde_json::from_value(serde_json::json!({ "lr_schedule": "constant" })).expect("parses");
        assert_eq!(parsed.lr_schedule, LrSchedule::Constant);
    }

    #[test]
    fn explained_variance_is_one_for_a_perfect_critic_and_zero_for_a_constant() {
        let returns = [1.0f32, 2.0, 3.0, 4.0];
        assert!((explained_variance(&returns, &returns) - 1.0).abs() < 1e-12);
        assert!(explained_variance(&[2.5; 4], &returns).abs() < 1e-12);
        assert!(explained_variance(&[0.0; 2], &[1.0; 2]).is_nan());
    }

    #[test]
    fn validation_names_the_field() {
        assert!(PpoConfig::default().validate().is_ok());
        let field = |config: PpoConfig| config.validate().expect_err("invalid").field;
        assert_eq!(field(PpoConfig { minibatches: 3, ..Default::default() }).as_deref(), Some("minibatches"));
        assert_eq!(field(PpoConfig { n_envs: 0, ..Default::default() }).as_deref(), Some("n_envs"));
        assert_eq!(field(PpoConfig { lr: 0.0, ..Default::default() }).as_deref(), Some("lr"));
        assert_eq!(field(PpoConfig { max_grad_norm: -1.0, ..Default::default() }).as_deref(), Some("max_grad_norm"));
        assert_eq!(field(PpoConfig { gamma: 1.5, ..Default::default() }).as_deref(), Some("gamma"));
        assert_eq!(field(PpoConfig { clip: 0.0, ..Default::default() }).as_deref(), Some("clip"));
        let parsed: PpoConfig = serde_json::from_str(r#"{"lr": 1e-3}"#).expect("parses");
        assert_eq!(parsed, PpoConfig { lr: 1e-3, ..PpoConfig::default() });
        assert!(serde_json::from_str::<PpoConfig>(r#"{"learning_rate": 1e-3}"#).is_err());
    }
}
