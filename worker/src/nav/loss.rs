//! The PPO loss: clipped surrogate, clipped value loss, entropy bonus, and the update's diagnostics.
//! Section V trains the policy with PPO as CrowdNav++ does; its conventions (RL.md: ikostrikov's PPO) are followed here.
//!
//! With `ratio = exp(log pi_new - log pi_old)` per sample and advantages `A`:
//! - policy loss `-mean(min(ratio A, clip(ratio, 1 - eps, 1 + eps) A))`;
//! - value loss `0.5 mean(max((V - R)^2, (V_clip - R)^2))` with
//!   `V_clip = V_old + clip(V - V_old, -value_clip, value_clip)` (CrowdNav++ and CleanRL
//!   alike; without `value_clip`, `0.5 mean((V - R)^2)`);
//! - total `policy + value_coef value - entropy_coef entropy`.
//!
//! Advantages are taken as given: CrowdNav++ normalises them once over the whole batch
//! (CleanRL per minibatch), which is the caller's business.
//! Diagnostics: `approx_kl = mean((ratio - 1) - log ratio)` (CleanRL's low-variance
//! estimator, >= 0) and the clip fraction `mean(|ratio - 1| > eps)`.

use burn::tensor::Tensor;

use crate::job::ConfigError;

/// The loss coefficients (CrowdNav++'s values by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PpoLossConfig {
    /// Clip range eps of the ratio (0.2).
    pub clip: f64,
    /// Clip range of the value around the old value (0.2); `None` for no value clipping.
    pub value_clip: Option<f64>,
    /// Weight of the value loss in the total (0.5).
    pub value_coef: f64,
    /// Weight of the entropy bonus (0).
    pub entropy_coef: f64,
}

impl Default for PpoLossConfig {
    fn default() -> Self {
        Self { clip: 0.2, value_clip: Some(0.2), value_coef: 0.5, entropy_coef: 0.0 }
    }
}

impl PpoLossConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.clip.is_finite() && 0.0 < self.clip && self.clip < 1.0) {
            return Err(ConfigError::field("clip", "must be in (0, 1)"));
        }
        if let Some(value_clip) = self.value_clip {
            ConfigError::check_positive("value_clip", value_clip, 1e6)?;
        }
        // Weights beyond 1e3 only rescale the loss Adam normalises away, or drown the surrogate.
        ConfigError::check_range("value_coef", self.value_coef, 0.0..=1e3)?;
        ConfigError::check_range("entropy_coef", self.entropy_coef, 0.0..=1e3)?;
        Ok(())
    }
}

/// One minibatch's inputs, flattened over time and environments.
#[derive(Debug, Clone)]
pub struct PpoInputs {
    /// log pi_new(a | s) of the stored actions, `[n]`.
    pub log_prob: Tensor<1>,
    /// log pi_old(a | s) stored by the rollout, `[n]`.
    pub old_log_prob: Tensor<1>,
    /// Advantages, `[n]` (already normalised if wanted).
    pub advantages: Tensor<1>,
    /// V_new(s), `[n]`.
    pub value: Tensor<1>,
    /// V_old(s) stored by the rollout, `[n]`.
    pub old_value: Tensor<1>,
    /// Return targets R = A_unnormalised + V_old, `[n]`.
    pub returns: Tensor<1>,
    /// The policy's entropy, `[1]` (state-independent log-std) or `[n]`; its mean is used.
    pub entropy: Tensor<1>,
}

/// The loss terms of one minibatch, each `[1]`.
#[derive(Debug, Clone)]
pub struct PpoLoss {
    /// What to differentiate: `policy + value_coef value - entropy_coef entropy`.
    pub total: Tensor<1>,
    /// The clipped surrogate loss.
    pub policy: Tensor<1>,
    /// The (clipped) value loss, with its factor 0.5.
    pub value: Tensor<1>,
    /// The mean entropy.
    pub entropy: Tensor<1>,
    /// `mean((ratio - 1) - log ratio)`, no gradient.
    pub approx_kl: Tensor<1>,
    /// Share of samples with `|ratio - 1| > clip`, no gradient.
    pub clip_fraction: Tensor<1>,
}

/// [`PpoLoss`] read back to the host, for the metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PpoStats {
    /// The total loss.
    pub total: f64,
    /// The clipped surrogate loss.
    pub policy: f64,
    /// The value loss.
    pub value: f64,
    /// The mean entropy.
    pub entropy: f64,
    /// CleanRL's approximate KL divergence.
    pub approx_kl: f64,
    /// The clip fraction.
    pub clip_fraction: f64,
}

impl PpoStats {
    /// Adds `weight` times `other`'s terms (a part's share of a minibatch's mean).
    pub fn add(&mut self, other: &Self, weight: f64) {
        self.total += weight * other.total;
        self.policy += weight * other.policy;
        self.value += weight * other.value;
        self.entropy += weight * other.entropy;
        self.approx_kl += weight * other.approx_kl;
        self.clip_fraction += weight * other.clip_fraction;
    }
}

impl PpoLoss {
    /// Reads every term back to the host (one sync per term).
    pub fn stats(&self) -> PpoStats {
        let read = |t: &Tensor<1>| f64::from(t.clone().detach().into_scalar::<f32>());
        PpoStats {
            total: read(&self.total),
            policy: read(&self.policy),
            value: read(&self.value),
            entropy: read(&self.entropy),
            approx_kl: read(&self.approx_kl),
            clip_fraction: read(&self.clip_fraction),
        }
    }
}

/// The PPO loss of one minibatch.
///
/// # Shapes
/// - every field of `inputs`: `[n]` (`entropy` also `[1]`)
/// - output: terms of `[1]`
pub fn ppo_loss(config: &PpoLossConfig, inputs: PpoInputs) -> PpoLoss {
    let PpoInputs { log_prob, old_log_prob, advantages, value, old_value, returns, entropy } = inputs;
    let eps = config.clip;

    let log_ratio = log_prob - old_log_prob; // [n]
    let ratio = log_ratio.clone().exp(); // [n]
    let unclipped = ratio.clone() * advantages.clone();
    let clipped = ratio.clone().clamp(1.0 - eps, 1.0 + eps) * advantages;
    let policy = unclipped.min_pair(clipped).mean().neg();

    let error = value.clone() - returns.clone();
    let squared = error.clone() * error;
    let squared = match config.value_clip {
        Some(value_clip) => {
            let clipped_value = old_value.clone() + (value - old_value).clamp(-value_clip, value_clip);
            let clipped_error = clipped_value - returns;
            squared.max_pair(clipped_error.clone() * clipped_error)
        }
        None => squared,
    };
    let value = squared.mean().mul_scalar(0.5);
    let entropy = entropy.mean();

    let total =
        policy.clone() + value.clone().mul_scalar(config.value_coef) - entropy.clone().mul_scalar(config.entropy_coef);

    let ratio = ratio.detach();
    let approx_kl = (ratio.clone().sub_scalar(1.0) - log_ratio.detach()).mean();
    let clip_fraction = ratio.sub_scalar(1.0).abs().greater_elem(eps).float().mean();
    PpoLoss { total, policy, value, entropy, approx_kl, clip_fraction }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;

    use super::*;

    fn t(values: &[f32]) -> Tensor<1> {
        Tensor::from_data(values, &Device::flex())
    }

    fn close(got: f64, want: f64) -> bool {
        (got - want).abs() < 1e-5
    }

    /// Inputs whose ratios are exactly `ratios` (old log-prob 0).
    fn with_ratios(ratios: &[f32], advantages: &[f32]) -> PpoInputs {
        let logs: Vec<f32> = ratios.iter().map(|r| r.ln()).collect();
        let zeros = vec![0.0f32; ratios.len()];
        PpoInputs {
            log_prob: t(&logs),
            old_log_prob: t(&zeros),
            advantages: t(advantages),
            value: t(&zeros),
            old_value: t(&zeros),
            returns: t(&zeros),
            entropy: t(&[0.0]),
        }
    }

    #[test]
    fn the_surrogate_clips_where_it_should() {
        let config = PpoLossConfig::default();
        // A > 0: ratio 1.1 inside (1.1 A), 1.5 outside (clipped to 1.2 A), 0.5 below
        // (min picks the unclipped 0.5 A: no clipping of a worse action).
        // A < 0: ratio 0.9 inside (0.9 A), 0.5 below (clipped: 0.8 A), 1.5 above
        // (min picks the unclipped 1.5 A).
        let ratios = [1.1, 1.5, 0.5, 0.9, 0.5, 1.5];
        let advantages = [2.0, 2.0, 2.0, -1.0, -1.0, -1.0];
        let stats = ppo_loss(&config, with_ratios(&ratios, &advantages)).stats();
        let objective = [1.1 * 2.0, 1.2 * 2.0, 0.5 * 2.0, -0.9, -0.8, -1.5];
        let want = -objective.iter().sum::<f64>() / 6.0;
        assert!(close(stats.policy, want), "{} vs {want}", stats.policy);
        // |ratio - 1| > 0.2 for 1.5, 0.5, 0.5, 1.5.
        assert!(close(stats.clip_fraction, 4.0 / 6.0), "{}", stats.clip_fraction);
        // approx_kl = mean(r - 1 - ln r).
        let kl = ratios.iter().map(|&r| f64::from(r) - 1.0 - f64::from(r).ln()).sum::<f64>() / 6.0;
        assert!(close(stats.approx_kl, kl), "{} vs {kl}", stats.approx_kl);
        assert!(close(stats.total, want), "values and entropy are zero");
    }

    #[test]
    fn the_clipped_part_has_no_gradient() {
        // Gradient of the policy loss w.r.t. log pi: -ratio A / n where the unclipped
        // term is the minimum (ratio 1.1, A 2 inside; ratio 1.5, A -1 above the range),
        // 0 where the clipped one is (ratio 1.5, A 2).
        let device = crate::tensor::device::training_device();
        let log_prob = Tensor::<1>::from_data([1.1f32.ln(), 1.5f32.ln(), 1.5f32.ln()], &device).require_grad();
        let zeros = Tensor::<1>::zeros([3], &device);
        let inputs = PpoInputs {
            log_prob: log_prob.clone(),
            old_log_prob: zeros.clone(),
            advantages: Tensor::from_data([2.0f32, 2.0, -1.0], &device),
            value: zeros.clone(),
            old_value: zeros.clone(),
            returns: zeros,
            entropy: Tensor::zeros([1], &device),
        };
        let grads = ppo_loss(&PpoLossConfig::default(), inputs).total.backward();
        let got: Vec<f32> = log_prob.grad(&grads).expect("gradient").into_data().try_to_vec::<f32>().expect("f32");
        let want = [-1.1 * 2.0 / 3.0, 0.0, 1.5 / 3.0];
        for (g, w) in got.iter().zip(want) {
            assert!((f64::from(*g) - w).abs() < 1e-5, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn the_value_loss_takes_the_larger_of_clipped_and_unclipped() {
        // Returns 1; old value 0. V = 0.1 (inside the clip): both errors 0.81.
        // V = 0.5 (clipped to 0.2): max(0.25, 0.64) = 0.64.
        // V = 1.5 (clipped to 0.2): max(0.25, 0.64) = 0.64.
        // V = -0.5 (clipped to -0.2): max(2.25, 1.44) = 2.25.
        let zeros = [0.0f32; 4];
        let inputs = PpoInputs {
            log_prob: t(&zeros),
            old_log_prob: t(&zeros),
            advantages: t(&zeros),
            value: t(&[0.1, 0.5, 1.5, -0.5]),
            old_value: t(&zeros),
            returns: t(&[1.0; 4]),
            entropy: t(&[1.25]),
        };
        let config = PpoLossConfig { entropy_coef: 0.01, ..PpoLossConfig::default() };
        let stats = ppo_loss(&config, inputs.clone()).stats();
        let want = 0.5 * (0.81 + 0.64 + 0.64 + 2.25) / 4.0;
        assert!(close(stats.value, want), "{} vs {want}", stats.value);
        assert!(close(stats.entropy, 1.25));
        assert!(close(stats.total, 0.5 * want - 0.01 * 1.25), "{}", stats.total);
        assert!(close(stats.policy, 0.0) && close(stats.approx_kl, 0.0) && close(stats.clip_fraction, 0.0));
        // Without value clipping: 0.5 mean((V - R)^2).
        let unclipped = PpoLossConfig { value_clip: None, ..PpoLossConfig::default() };
        let want = 0.5 * (0.81 + 0.25 + 0.25 + 2.25) / 4.0;
        assert!(close(ppo_loss(&unclipped, inputs).stats().value, want));
    }

    #[test]
    fn validation_names_the_field() {
        assert!(PpoLossConfig::default().validate().is_ok());
        let field = |config: PpoLossConfig| config.validate().expect_err("invalid").field;
        assert_eq!(field(PpoLossConfig { clip: 0.0, ..Default::default() }).as_deref(), Some("clip"));
        assert_eq!(
            field(PpoLossConfig { value_clip: Some(-1.0), ..Default::default() }).as_deref(),
            Some("value_clip")
        );
        assert_eq!(field(PpoLossConfig { value_coef: f64::NAN, ..Default::default() }).as_deref(), Some("value_coef"));
        assert_eq!(field(PpoLossConfig { entropy_coef: -0.1, ..Default::default() }).as_deref(), Some("entropy_coef"));
    }
}
