//! RolloutBuffer storage for recurrent PPO: `n_steps x n_envs` steps of features, actions,
//! log-probs, values, rewards and dones, and minibatches of whole environment sequences (Section V).
//!
//! As CrowdNav++'s recurrent generator: a minibatch is a set of whole environments, each with
//! its full `n_steps` sequence, replayed from the GRU state it had at rollout step 0, with the
//! state reset to zero BEFORE the step that follows a `done` (CrowdNav++ multiplies the state
//! by `1 - done`). All per-step arrays are flat and time-major: entry `t * n_envs + e`.
//!
//! The stored initial state is the one the policy was fed at step 0, i.e. already zero for an
//! environment whose episode ended at the previous rollout's last step; the reset flags of
//! step 0 are therefore always false.

use rand::Rng;
use rand::seq::SliceRandom;

use super::features::{FeatureBatch, FeatureError, FeatureLayout};
use super::gae::{Gae, GaeError, GaeInput, normalize_advantages};

/// Components of an action: the holonomic velocity `(vx, vy)`.
pub const ACTION_DIM: usize = 2;

/// Why the rollout cannot be stored or cut.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RolloutError {
    /// A size of zero.
    #[error("{name} must be at least 1")]
    Zero {
        /// The size's name.
        name: &'static str,
    },
    /// Minibatches of unequal environment counts.
    #[error("n_minibatches = {n_minibatches} must divide n_envs = {n_envs} evenly")]
    Minibatches {
        /// Minibatches asked for.
        n_minibatches: usize,
        /// Environments in the rollout.
        n_envs: usize,
    },
    /// A step index past the rollout.
    #[error("step {step} is outside a rollout of {n_steps} steps")]
    Step {
        /// The index asked for.
        step: usize,
        /// Steps in the rollout.
        n_steps: usize,
    },
    /// An argument of the wrong length.
    #[error("{name} has {len} entries, expected {expected}")]
    Shape {
        /// The argument.
        name: &'static str,
        /// Its length.
        len: usize,
        /// The length the rollout's sizes imply.
        expected: usize,
    },
    /// Advantages asked for before every step was recorded.
    #[error("step {step} has not been recorded")]
    Incomplete {
        /// The first missing step.
        step: usize,
    },
    /// Minibatches asked for before the advantages.
    #[error("advantages have not been computed since the last record")]
    NoAdvantages,
    /// The features did not fit.
    #[error(transparent)]
    Features(#[from] FeatureError),
    /// GAE refused its input.
    #[error(transparent)]
    Gae(#[from] GaeError),
}

/// The rollout's sizes (CrowdNav++: 16 environments x 30 steps, GRU hidden 128).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutConfig {
    /// Steps per environment per rollout.
    pub n_steps: usize,
    /// Environments stepped together.
    pub n_envs: usize,
    /// The GRU's hidden size.
    pub hidden: usize,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self { n_steps: 30, n_envs: 16, hidden: 128 }
    }
}

/// What one step adds for every environment, each `[n_envs]` (actions `[n_envs, 2]`).
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// The actions taken, unclipped (CrowdNav++ stores the raw Gaussian sample).
    pub actions: &'a [f32],
    /// Their log-probabilities under the acting policy (summed over both components).
    pub log_probs: &'a [f32],
    /// The critic's values of the states acted in.
    pub values: &'a [f32],
    /// The rewards received.
    pub rewards: &'a [f32],
    /// Whether each episode ended after this action (timeouts included).
    pub dones: &'a [bool],
}

/// One minibatch: whole `n_steps` sequences of `m` environments, time-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Minibatch {
    /// The rollout's environment indices, in the order of the minibatch's columns.
    pub envs: Vec<usize>,
    /// The GRU state fed at step 0, `[m, hidden]`.
    pub initial_hidden: Vec<f32>,
    /// Reset the state to zero before step `t` (the previous step ended an episode), `[T, m]`.
    pub reset_before: Vec<bool>,
    /// Features, `T * m` environments, row `t * m + j`.
    pub features: FeatureBatch,
    /// `[T, m, 2]`.
    pub actions: Vec<f32>,
    /// The acting policy's log-probabilities, `[T, m]`.
    pub old_log_probs: Vec<f32>,
    /// The acting critic's values, `[T, m]`.
    pub old_values: Vec<f32>,
    /// The (normalised, if asked) advantages, `[T, m]`.
    pub advantages: Vec<f32>,
    /// The returns, `[T, m]`.
    pub returns: Vec<f32>,
}

/// One PPO iteration's experience.
#[derive(Debug, Clone)]
pub struct RolloutBuffer {
    config: RolloutConfig,
    features: Vec<FeatureBatch>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    initial_hidden: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    recorded: Vec<bool>,
    advantages_ready: bool,
}

impl RolloutBuffer {
    /// Zeroed storage for `config`, features in `layout`.
    pub fn new(config: RolloutConfig, layout: FeatureLayout) -> Result<Self, RolloutError> {
        let RolloutConfig { n_steps, n_envs, hidden } = config;
        for (name, size) in [("n_steps", n_steps), ("n_envs", n_envs), ("hidden", hidden)] {
            if size == 0 {
                return Err(RolloutError::Zero { name });
            }
        }
        let len = n_steps * n_envs;
        Ok(Self {
            config,
            features: (0..n_steps).map(|_| FeatureBatch::new(layout, n_envs)).collect(),
            actions: vec![0.0; len * ACTION_DIM],
            log_probs: vec![0.0; len],
            values: vec![0.0; len],
            rewards: vec![0.0; len],
            dones: vec![false; len],
            initial_hidden: vec![0.0; n_envs * hidden],
            advantages: vec![0.0; len],
            returns: vec![0.0; len],
            recorded: vec![false; n_steps],
            advantages_ready: false,
        })
    }

    /// The sizes.
    pub fn config(&self) -> RolloutConfig {
        self.config
    }

    /// Marks every step unrecorded for the next iteration; keeps the buffers.
    pub fn clear(&mut self) {
        self.recorded.fill(false);
        self.advantages_ready = false;
    }

    /// Step `t`'s features, `[n_envs]`.
    pub fn features(&self, t: usize) -> Result<&FeatureBatch, RolloutError> {
        self.check_step(t)?;
        Ok(&self.features[t])
    }

    /// Step `t`'s features to fill (e.g. [`FeatureBatch::fill`] with the observations acted on).
    pub fn features_mut(&mut self, t: usize) -> Result<&mut FeatureBatch, RolloutError> {
        self.check_step(t)?;
        Ok(&mut self.features[t])
    }

    /// Stores step `t`'s actions, log-probs, values, rewards and dones.
    pub fn record(&mut self, t: usize, step: &StepRecord<'_>) -> Result<(), RolloutError> {
        self.check_step(t)?;
        let n = self.config.n_envs;
        check("features", self.features[t].len(), n)?;
        check("actions", step.actions.len(), n * ACTION_DIM)?;
        for (name, len) in [("log_probs", step.log_probs.len()), ("values", step.values.len())] {
            check(name, len, n)?;
        }
        check("rewards", step.rewards.len(), n)?;
        check("dones", step.dones.len(), n)?;
        self.actions[t * n * ACTION_DIM..][..n * ACTION_DIM].copy_from_slice(step.actions);
        self.log_probs[t * n..][..n].copy_from_slice(step.log_probs);
        self.values[t * n..][..n].copy_from_slice(step.values);
        self.rewards[t * n..][..n].copy_from_slice(step.rewards);
        self.dones[t * n..][..n].copy_from_slice(step.dones);
        self.recorded[t] = true;
        self.advantages_ready = false;
        Ok(())
    }

    /// Stores the GRU state fed at step 0, `[n_envs, hidden]`.
    pub fn set_initial_hidden(&mut self, hidden: &[f32]) -> Result<(), RolloutError> {
        check("initial hidden", hidden.len(), self.initial_hidden.len())?;
        self.initial_hidden.copy_from_slice(hidden);
        Ok(())
    }

    /// GAE over the whole rollout with `bootstrap = V(s_T)` per environment, then (if asked)
    /// the whole-batch normalisation of CrowdNav++. Returns use the unnormalised advantages.
    pub fn compute_advantages(&mut self, gae: &Gae, bootstrap: &[f32], normalize: bool) -> Result<(), RolloutError> {
        if let Some(step) = self.recorded.iter().position(|&done| !done) {
            return Err(RolloutError::Incomplete { step });
        }
        let input = GaeInput {
            n_envs: self.config.n_envs,
            rewards: &self.rewards,
            values: &self.values,
            dones: &self.dones,
            bootstrap,
        };
        gae.compute(&input, &mut self.advantages, &mut self.returns)?;
        if normalize {
            normalize_advantages(&mut self.advantages);
        }
        self.advantages_ready = true;
        Ok(())
    }

    /// `[n_envs, hidden]`.
    pub fn initial_hidden(&self) -> &[f32] {
        &self.initial_hidden
    }

    /// `[T, n_envs, 2]`.
    pub fn actions(&self) -> &[f32] {
        &self.actions
    }

    /// `[T, n_envs]`.
    pub fn log_probs(&self) -> &[f32] {
        &self.log_probs
    }

    /// `[T, n_envs]`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// `[T, n_envs]`.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// `[T, n_envs]`.
    pub fn dones(&self) -> &[bool] {
        &self.dones
    }

    /// `[T, n_envs]`, valid after [`RolloutBuffer::compute_advantages`].
    pub fn advantages(&self) -> &[f32] {
        &self.advantages
    }

    /// `[T, n_envs]`, valid after [`RolloutBuffer::compute_advantages`].
    pub fn returns(&self) -> &[f32] {
        &self.returns
    }

    /// The environments shuffled by `rng` and cut into `n_minibatches` equal groups, each
    /// gathered with its whole sequence (CrowdNav++: 2 minibatches of 8 environments).
    pub fn minibatches<R: Rng + ?Sized>(
        &self,
        n_minibatches: usize,
        rng: &mut R,
    ) -> Result<Vec<Minibatch>, RolloutError> {
        Ok(self.minibatch_parts(n_minibatches, 1, rng)?.into_iter().flatten().collect())
    }

    /// [`RolloutBuffer::minibatches`] (the same shuffle), each minibatch cut into `parts` groups
    /// of whole sequences whose sizes differ by at most one (fewer where the minibatch has
    /// fewer environments), for the update to differentiate side by side.
    pub fn minibatch_parts<R: Rng + ?Sized>(
        &self,
        n_minibatches: usize,
        parts: usize,
        rng: &mut R,
    ) -> Result<Vec<Vec<Minibatch>>, RolloutError> {
        let n_envs = self.config.n_envs;
        if n_minibatches == 0 {
            return Err(RolloutError::Zero { name: "n_minibatches" });
        }
        if parts == 0 {
            return Err(RolloutError::Zero { name: "parts" });
        }
        if !n_envs.is_multiple_of(n_minibatches) {
            return Err(RolloutError::Minibatches { n_minibatches, n_envs });
        }
        if !self.advantages_ready {
            return Err(RolloutError::NoAdvantages);
        }
        let mut order: Vec<usize> = (0..n_envs).collect();
        order.shuffle(rng);
        order
            .chunks(n_envs / n_minibatches)
            .map(|envs| even_parts(envs, parts).map(|part| self.gather(part)).collect())
            .collect()
    }

    /// The minibatch of environments `envs`, their columns in that order.
    fn gather(&self, envs: &[usize]) -> Result<Minibatch, RolloutError> {
        let (n_steps, n, hidden) = (self.config.n_steps, self.config.n_envs, self.config.hidden);
        let m = envs.len();
        let layout = self.features[0].layout();
        let mut batch = Minibatch {
            envs: envs.to_vec(),
            initial_hidden: envs.iter().flat_map(|&e| &self.initial_hidden[e * hidden..][..hidden]).copied().collect(),
            reset_before: Vec::with_capacity(n_steps * m),
            features: FeatureBatch::new(layout, n_steps * m),
            actions: Vec::with_capacity(n_steps * m * ACTION_DIM),
            old_log_probs: Vec::with_capacity(n_steps * m),
            old_values: Vec::with_capacity(n_steps * m),
            advantages: Vec::with_capacity(n_steps * m),
            returns: Vec::with_capacity(n_steps * m),
        };
        for t in 0..n_steps {
            for (j, &e) in envs.iter().enumerate() {
                let i = t * n + e;
                batch.reset_before.push(t > 0 && self.dones[i - n]);
                batch.features.copy_env(t * m + j, &self.features[t], e)?;
                batch.actions.extend_from_slice(&self.actions[i * ACTION_DIM..][..ACTION_DIM]);
                batch.old_log_probs.push(self.log_probs[i]);
                batch.old_values.push(self.values[i]);
                batch.advantages.push(self.advantages[i]);
                batch.returns.push(self.returns[i]);
            }
        }
        Ok(batch)
    }

    fn check_step(&self, step: usize) -> Result<(), RolloutError> {
        let n_steps = self.config.n_steps;
        if step < n_steps { Ok(()) } else { Err(RolloutError::Step { step, n_steps }) }
    }
}

/// `items` cut in order into `min(parts, len)` runs whose lengths differ by at most one,
/// the longer runs first.
fn even_parts<T>(items: &[T], parts: usize) -> impl Iterator<Item = &[T]> {
    let parts = parts.clamp(1, items.len().max(1));
    let (base, extra) = (items.len() / parts, items.len() % parts);
    (0..parts).scan(0, move |start, k| {
        let len = base + usize::from(k < extra);
        let run = &items[*start..*start + len];
        *start += len;
        Some(run)
    })
}

fn check(name: &'static str, len: usize, expected: usize) -> Result<(), RolloutError> {
    if len == expected { Ok(()) } else { Err(RolloutError::Shape { name, len, expected }) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::features::EntityFeatures;
    use crate::sim::env::{Observation, RobotState};
    use crate::sim::geometry::Vec2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const T: usize = 3;
    const N: usize = 4;
    const H: usize = 2;

    fn layout() -> FeatureLayout {
        FeatureLayout::new(2, 1, EntityFeatures::Offsets).unwrap()
    }

    /// Env `e` at step `t`: the robot at (t, e), so features identify the step and env.
    fn observation(t: usize, e: usize) -> Observation {
        let robot =
            RobotState { position: Vec2::new(t as f64, e as f64), v_max: 1.0, radius: 0.3, ..Default::default() };
        Observation { robot, ..Observation::default() }
    }

    /// A full rollout: value `10 t + e`, reward 1, env 1 done after step 0, env 2 after step 1.
    fn rollout() -> RolloutBuffer {
        let config = RolloutConfig { n_steps: T, n_envs: N, hidden: H };
        let mut rollout = RolloutBuffer::new(config, layout()).unwrap();
        let hidden: Vec<f32> = (0..N * H).map(|i| i as f32).collect();
        rollout.set_initial_hidden(&hidden).unwrap();
        for t in 0..T {
            let observations: Vec<_> = (0..N).map(|e| observation(t, e)).collect();
            rollout.features_mut(t).unwrap().fill(&observations).unwrap();
            let values: Vec<f32> = (0..N).map(|e| (10 * t + e) as f32).collect();
            let actions: Vec<f32> = (0..N * ACTION_DIM).map(|i| (100 * t + i) as f32).collect();
            let dones: Vec<bool> = (0..N).map(|e| (e, t) == (1, 0) || (e, t) == (2, 1)).collect();
            let record = StepRecord {
                actions: &actions,
                log_probs: &values,
                values: &values,
                rewards: &[1.0; N],
                dones: &dones,
            };
            rollout.record(t, &record).unwrap();
        }
        rollout
    }

    #[test]
    fn default_sizes_are_crowdnavs() {
        let layout = FeatureLayout::new(30, 5, EntityFeatures::Offsets).unwrap();
        let rollout = RolloutBuffer::new(RolloutConfig::default(), layout).unwrap();
        assert_eq!(rollout.config(), RolloutConfig { n_steps: 30, n_envs: 16, hidden: 128 });
        let features = rollout.features(29).unwrap();
        assert_eq!(features.robot_shape(), [16, 7]);
        assert_eq!(features.entity_shape(), [16, 30, 14]);
        assert_eq!(features.pair_mask_shape(), [16, 30, 30]);
        assert_eq!(rollout.actions().len(), 30 * 16 * 2);
        assert_eq!(rollout.values().len(), 30 * 16);
        assert_eq!(rollout.initial_hidden().len(), 16 * 128);
        assert_eq!(rollout.features(30).unwrap_err(), RolloutError::Step { step: 30, n_steps: 30 });
    }

    #[test]
    fn bad_sizes_and_shapes_are_errors() {
        let zero = RolloutConfig { n_envs: 0, ..RolloutConfig::default() };
        assert_eq!(RolloutBuffer::new(zero, layout()).unwrap_err(), RolloutError::Zero { name: "n_envs" });
        let mut rollout = rollout();
        let short = StepRecord {
            actions: &[0.0; N],
            log_probs: &[0.0; N],
            values: &[0.0; N],
            rewards: &[0.0; N],
            dones: &[false; N],
        };
        let err = rollout.record(0, &short).unwrap_err();
        assert_eq!(err, RolloutError::Shape { name: "actions", len: N, expected: 2 * N });
        assert!(matches!(rollout.set_initial_hidden(&[0.0; 3]), Err(RolloutError::Shape { .. })));
        rollout.features_mut(1).unwrap().resize(N - 1);
        let full = StepRecord { actions: &[0.0; 2 * N], ..short };
        assert_eq!(
            rollout.record(1, &full).unwrap_err(),
            RolloutError::Shape { name: "features", len: N - 1, expected: N }
        );
    }

    #[test]
    fn advantages_need_every_step_and_minibatches_need_advantages() {
        let mut rollout = rollout();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(rollout.minibatches(2, &mut rng).unwrap_err(), RolloutError::NoAdvantages);
        rollout.clear();
        let gae = Gae::new(0.99, 0.95).unwrap();
        assert_eq!(
            rollout.compute_advantages(&gae, &[0.0; N], true).unwrap_err(),
            RolloutError::Incomplete { step: 0 }
        );
        let mut rollout = self::rollout();
        assert!(matches!(rollout.compute_advantages(&gae, &[0.0; 3], true), Err(RolloutError::Gae(_))));
        rollout.compute_advantages(&gae, &[0.0; N], true).unwrap();
        let mean = rollout.advantages().iter().sum::<f32>() / (T * N) as f32;
        assert!(mean.abs() < 1e-5, "{mean}");
    }

    #[test]
    fn minibatch_counts_must_divide_the_environments() {
        let mut rollout = rollout();
        rollout.compute_advantages(&Gae::new(0.99, 0.95).unwrap(), &[0.0; N], false).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let err = rollout.minibatches(3, &mut rng).unwrap_err();
        assert_eq!(err, RolloutError::Minibatches { n_minibatches: 3, n_envs: 4 });
        assert!(err.to_string().contains("must divide n_envs = 4"), "{err}");
        assert_eq!(rollout.minibatches(0, &mut rng).unwrap_err(), RolloutError::Zero { name: "n_minibatches" });
    }

    #[test]
    fn minibatches_partition_the_environments() {
        let mut rollout = rollout();
        rollout.compute_advantages(&Gae::new(0.99, 0.95).unwrap(), &[0.0; N], false).unwrap();
        let envs = |seed: u64, k: usize| -> Vec<Vec<usize>> {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rollout.minibatches(k, &mut rng).unwrap().into_iter().map(|mb| mb.envs).collect()
        };
        for k in [1, 2, 4] {
            let groups = envs(7, k);
            assert_eq!(groups.len(), k);
            assert!(groups.iter().all(|g| g.len() == N / k));
            let mut all: Vec<usize> = groups.concat();
            all.sort();
            assert_eq!(all, (0..N).collect::<Vec<_>>());
        }
        assert_eq!(envs(7, 2), envs(7, 2));
        assert!((0..20).any(|seed| envs(seed, 2) != envs(7, 2)), "the shuffle ignores the rng");
    }

    #[test]
    fn minibatch_parts_cut_the_same_minibatches_in_order() {
        let mut rollout = rollout();
        rollout.compute_advantages(&Gae::new(0.99, 0.95).unwrap(), &[0.0; N], false).unwrap();
        let whole: Vec<Vec<usize>> =
            rollout.minibatches(1, &mut ChaCha8Rng::seed_from_u64(5)).unwrap().into_iter().map(|mb| mb.envs).collect();
        let parts = rollout.minibatch_parts(1, 3, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        assert_eq!(parts.len(), 1);
        let cut: Vec<Vec<usize>> = parts[0].iter().map(|part| part.envs.clone()).collect();
        assert_eq!(cut.iter().map(Vec::len).collect::<Vec<_>>(), [2, 1, 1], "N = 4 in 3 parts");
        assert_eq!(cut.concat(), whole[0], "the same shuffle, cut in order");
        for part in &parts[0] {
            assert_eq!(part.returns.len(), T * part.envs.len(), "whole sequences");
        }
        let more = rollout.minibatch_parts(2, 5, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        assert!(more.iter().all(|parts| parts.len() == 2), "never more parts than sequences");
        assert_eq!(
            rollout.minibatch_parts(1, 0, &mut ChaCha8Rng::seed_from_u64(5)).unwrap_err(),
            RolloutError::Zero { name: "parts" }
        );
    }

    #[test]
    fn minibatches_carry_whole_sequences_hidden_state_and_resets() {
        let mut rollout = rollout();
        rollout.compute_advantages(&Gae::new(0.99, 0.95).unwrap(), &[0.0; N], false).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for mb in rollout.minibatches(2, &mut rng).unwrap() {
            let m = mb.envs.len();
            assert_eq!(mb.features.len(), T * m);
            assert_eq!(mb.actions.len(), T * m * ACTION_DIM);
            for (j, &e) in mb.envs.iter().enumerate() {
                assert_eq!(&mb.initial_hidden[j * H..][..H], &rollout.initial_hidden()[e * H..][..H]);
                for t in 0..T {
                    let i = t * m + j;
                    assert_eq!(mb.old_values[i], (10 * t + e) as f32);
                    assert_eq!(mb.returns[i], rollout.returns()[t * N + e]);
                    assert_eq!(mb.advantages[i], rollout.advantages()[t * N + e]);
                    assert_eq!(&mb.actions[i * 2..][..2], &rollout.actions()[(t * N + e) * 2..][..2]);
                    assert_eq!(mb.features.env(i).unwrap(), rollout.features(t).unwrap().env(e).unwrap());
                    assert_eq!(mb.features.env(i).unwrap().robot[..2], [-(t as f32), -(e as f32)]);
                    // Env 1 ended after step 0, env 2 after step 1: reset before the next step.
                    let reset = (e, t) == (1, 1) || (e, t) == (2, 2);
                    assert_eq!(mb.reset_before[i], reset, "env {e} step {t}");
                }
            }
        }
    }
}
