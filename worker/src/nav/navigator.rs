//! A trained navigator as a simulator [`Policy`]: the policy network acting with its mean
//! action (Section V at evaluation; CrowdNav++'s deterministic test actions).
//!
//! One network step per observation from the GRU state kept since [`Policy::reset`]; the
//! action is the Gaussian's mean with its norm clipped to the robot's v_max, as in training.

use std::sync::Arc;

use burn::tensor::{Device, Tensor};

use super::checkpoint::PolicyHeader;
use super::config::max_entities;
use super::features::{FeatureBatch, FeatureLayout};
use super::network::PolicyNet;
use super::ppo::SequenceInput;
use crate::job::{JobContext, JobError};
use crate::sim::env::{EnvConfig, Observation};
use crate::sim::eval::{NavEvalConfig, Navigator};
use crate::sim::forecast::Forecaster;
use crate::sim::geometry::Vec2;
use crate::sim::policy::{Policy, PolicyName};
use crate::tensor::checkpoint;
use crate::tensor::to_host;

/// The policy network driving the robot with mean actions.
pub struct LearnedPolicy {
    net: PolicyNet,
    features: FeatureBatch,
    hidden: Tensor<2>,
    device: Device,
}

impl LearnedPolicy {
    /// `net` (on a non-autodiff device) acting in environments shaped like `env`.
    pub fn new(net: PolicyNet, env: &EnvConfig) -> Result<Self, JobError> {
        let layout = FeatureLayout::new(max_entities(&env.scenario), env.predict_steps, net.config.entity_features)
            .map_err(|err| JobError::Input(err.to_string()))?;
        let device = Device::flex();
        let hidden = net.initial_hidden(1, &device);
        Ok(Self { net, features: FeatureBatch::new(layout, 1), hidden, device })
    }
}

impl Policy for LearnedPolicy {
    fn reset(&mut self) {
        self.hidden = self.net.initial_hidden(1, &self.device);
    }

    fn act(&mut self, observation: &Observation) -> Vec2 {
        if let Err(err) = self.features.set(0, observation) {
            // The layout is built from the same scenario config the observations come from.
            panic!("observation does not fit the navigator's features: {err}");
        }
        let input = SequenceInput::new(&self.features, 1, 1, &self.device);
        let reset = Tensor::<2>::zeros([1, 1], &self.device);
        let (mean, _, _, hidden) = self.net.forward_sequence(
            input.robot,
            input.entities,
            input.mask,
            input.pair_mask,
            self.hidden.clone(),
            reset,
        );
        self.hidden = hidden;
        let mean = to_host(mean);
        let action = Vec2::new(f64::from(mean[0]), f64::from(mean[1]));
        clip_norm(action, observation.robot.v_max)
    }
}

/// A [`Navigator`] of `net` acting in `env` on the forecasts of `forecaster`.
pub fn learned(net: PolicyNet, env: &EnvConfig, forecaster: Arc<dyn Forecaster>) -> Result<Navigator, JobError> {
    // Fail here, not inside an episode, if the layout cannot be built.
    LearnedPolicy::new(net.clone(), env)?;
    let env = env.clone();
    let make = move || -> Box<dyn Policy> {
        Box::new(LearnedPolicy::new(net.clone(), &env).expect("the layout was built once already"))
    };
    Ok(Navigator { make: Box::new(make), forecaster })
}

/// Decodes navigator checkpoint bytes (from `what`); its header and the network on the
/// inference device.
pub fn load(bytes: &[u8], what: &str) -> Result<(PolicyHeader, PolicyNet), JobError> {
    let restored = checkpoint::decode::<PolicyNet>(bytes, &Device::flex())
        .map_err(|err| JobError::Input(format!("checkpoint {what}: {err}")))?;
    Ok((restored.header, restored.model))
}

/// The navigator `nav.eval` runs for `config`: a baseline, or the checkpoint's network
/// with the config's forecast, which must be the one it was trained with.
pub fn for_eval(config: &NavEvalConfig, ctx: &JobContext) -> Result<Navigator, JobError> {
    let forecaster = super::learned_forecast::forecaster(&config.forecast, &config.env, ctx)?;
    if let Some(navigator) = config.baseline(forecaster.clone()) {
        return Ok(navigator);
    }
    debug_assert_eq!(config.policy, PolicyName::Rl);
    let reference = config.checkpoint.as_ref().ok_or_else(|| JobError::Input("policy rl needs a checkpoint".into()))?;
    let (header, net) = load(&ctx.read_input(reference)?, &format!("{reference:?}"))?;
    if header.config.forecast != config.forecast {
        return Err(JobError::Input(format!(
            "the checkpoint was trained with forecast {:?}, the config asks for {:?}",
            header.config.forecast, config.forecast
        )));
    }
    learned(net, &config.env, forecaster)
}

/// `v` scaled down to norm `max` where it is longer.
pub fn clip_norm(v: Vec2, max: f64) -> Vec2 {
    let norm = v.length();
    match max < norm {
        true => v * (max / norm),
        false => v,
    }
}
