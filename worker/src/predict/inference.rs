//! Inference for the prediction endpoint: the request and reply shapes, their
//! checks, and the [`TrajectoryModel`] trait every servable model implements.
//!
//! A built-in constant-velocity model is always available (the paper's "RL
//! (constant velocity)" predictor of Table VI); trained relational models (Section IV)
//! implement the same trait and also return their inferred relations.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::sim::forecast::{ConstantVelocity, Forecaster, HistoryView};
use crate::sim::geometry::Vec2;

/// The most samples one request may ask for.
pub const MAX_SAMPLES: u32 = 100;

/// What a model accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelLimits {
    /// History steps the model reads: requests must give at least this many.
    pub history_len: usize,
    /// The most agents a scene may have.
    pub max_agents: usize,
    /// The longest horizon it predicts.
    pub max_horizon: usize,
}

/// One prediction request, already checked by [`PredictionRequest::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionRequest {
    histories: Vec<f32>,
    n_agents: usize,
    history_len: usize,
    agent_types: Option<Vec<i32>>,
    num_samples: usize,
    horizon: usize,
    seed: u64,
}

/// Why a request was refused; each names the field at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// No agent was given.
    #[error("histories: at least one agent is required")]
    NoAgents,
    /// More agents than the model takes.
    #[error("histories: {given} agents, the model takes at most {limit}")]
    TooManyAgents {
        /// Agents given.
        given: usize,
        /// The model's limit.
        limit: usize,
    },
    /// Agents with different history lengths.
    #[error("histories[{agent}]: {given} steps, but agent 0 has {expected}: histories must not be ragged")]
    Ragged {
        /// The agent at fault.
        agent: usize,
        /// Its steps.
        given: usize,
        /// Agent 0's steps.
        expected: usize,
    },
    /// A history shorter than the model reads.
    #[error("histories: {given} steps given, the model needs at least {needed}")]
    ShortHistory {
        /// Steps given.
        given: usize,
        /// Steps needed.
        needed: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("histories[{agent}][{step}]: coordinates must be finite")]
    NotFinite {
        /// The agent.
        agent: usize,
        /// The step.
        step: usize,
    },
    /// K outside 1..=100.
    #[error("num_samples: {0} is outside 1..=100")]
    Samples(u32),
    /// A horizon outside 1..=max.
    #[error("horizon: {given} is outside 1..={limit}")]
    Horizon {
        /// Asked for.
        given: u32,
        /// The model's limit.
        limit: usize,
    },
    /// Agent types not one per agent.
    #[error("agent_types: {given} given for {agents} agents")]
    AgentTypes {
        /// Types given.
        given: usize,
        /// Agents.
        agents: usize,
    },
}

impl PredictionRequest {
    /// Checks a request against a model's limits. `histories[i]` is agent i's
    /// positions, oldest first; only the last `limits.history_len` steps are read.
    pub fn new(
        histories: &[Vec<[f32; 2]>],
        agent_types: Option<Vec<i32>>,
        num_samples: u32,
        horizon: u32,
        seed: u64,
        limits: &ModelLimits,
    ) -> Result<Self, RequestError> {
        let n_agents = histories.len();
        if n_agents == 0 {
            return Err(RequestError::NoAgents);
        }
        if limits.max_agents < n_agents {
            return Err(RequestError::TooManyAgents { given: n_agents, limit: limits.max_agents });
        }
        let given = histories[0].len();
        if let Some((agent, history)) = histories.iter().enumerate().find(|(_, h)| h.len() != given) {
            return Err(RequestError::Ragged { agent, given: history.len(), expected: given });
        }
        let needed = limits.history_len.max(1);
        if given < needed {
            return Err(RequestError::ShortHistory { given, needed });
        }
        if !(1..=MAX_SAMPLES).contains(&num_samples) {
            return Err(RequestError::Samples(num_samples));
        }
        if horizon == 0 || limits.max_horizon < horizon as usize {
            return Err(RequestError::Horizon { given: horizon, limit: limits.max_horizon });
        }
        if let Some(types) = &agent_types
            && types.len() != n_agents
        {
            return Err(RequestError::AgentTypes { given: types.len(), agents: n_agents });
        }
        // Every step is checked, read or not: a NaN anywhere is a broken request.
        for (agent, history) in histories.iter().enumerate() {
            if let Some(step) = history.iter().position(|point| !point.iter().all(|v| v.is_finite())) {
                return Err(RequestError::NotFinite { agent, step });
            }
        }
        let mut flat = Vec::with_capacity(n_agents * needed * 2);
        for history in histories {
            for point in &history[given - needed..] {
                flat.extend_from_slice(point);
            }
        }
        Ok(Self {
            histories: flat,
            n_agents,
            history_len: needed,
            agent_types,
            num_samples: num_samples as usize,
            horizon: horizon as usize,
            seed,
        })
    }

    /// Positions, `[n_agents, history_len, 2]` row-major.
    pub fn histories(&self) -> &[f32] {
        &self.histories
    }

    /// Agents in the scene.
    pub fn n_agents(&self) -> usize {
        self.n_agents
    }

    /// History steps per agent.
    pub fn history_len(&self) -> usize {
        self.history_len
    }

    /// Agent types, one per agent, if given.
    pub fn agent_types(&self) -> Option<&[i32]> {
        self.agent_types.as_deref()
    }

    /// K.
    pub fn num_samples(&self) -> usize {
        self.num_samples
    }

    /// Steps to predict.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The seed of the sampling noise.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Whether this request, checked by [`PredictionRequest::new`] against some model's
    /// limits, also fits `limits` (a request is checked once, but may reach another model).
    pub fn check_fits(&self, limits: &ModelLimits) -> Result<(), InferenceError> {
        let (n, t_h, k, horizon) = (self.n_agents, self.history_len, self.num_samples, self.horizon);
        if t_h < limits.history_len {
            return Err(InferenceError(format!("{t_h} history steps given, the model reads {}", limits.history_len)));
        }
        if limits.max_agents < n {
            return Err(InferenceError(format!("{n} agents, the model takes 1..={}", limits.max_agents)));
        }
        if limits.max_horizon < horizon {
            return Err(InferenceError(format!("horizon {horizon}, the model predicts 1..={}", limits.max_horizon)));
        }
        debug_assert!(0 < n && (1..=MAX_SAMPLES as usize).contains(&k) && self.histories.len() == n * t_h * 2);
        Ok(())
    }
}

/// The relations a model inferred at one relational step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RelationalStep {
    /// The prediction step at which they were inferred (0: from the history).
    pub step: usize,
    /// Edge types.
    pub n_edge_types: usize,
    /// Edge-type probabilities, `[n_agents, n_agents, n_edge_types]`.
    pub edge_type_probs: Vec<f32>,
    /// Hyperedges (M).
    pub n_hyperedges: usize,
    /// Membership of agents in hyperedges, `[n_agents, n_hyperedges]`.
    pub incidence: Vec<f32>,
    /// Hyperedge types.
    pub n_hyperedge_types: usize,
    /// Hyperedge-type probabilities, `[n_hyperedges, n_hyperedge_types]`.
    pub hyperedge_type_probs: Vec<f32>,
}

/// A model's answer.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prediction {
    /// Samples, `[num_samples, n_agents, horizon, 2]` row-major, in the request's units.
    pub samples: Vec<f32>,
    /// Inferred relations, one entry per relational step (none for models without).
    pub relations: Vec<RelationalStep>,
    /// I_PIM, the probability of each agent belonging to each hyperedge, inferred
    /// from the history, `[n_agents, n_hyperedges]`; empty without a group branch.
    pub membership_probs: Vec<f32>,
}

/// A failure while predicting.
#[derive(Debug, thiserror::Error)]
#[error("prediction failed: {0}")]
pub struct InferenceError(pub String);

/// How much a reply carries, known before predicting.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReplySize {
    /// `f32` values: samples, relations and membership probabilities.
    pub values: usize,
    /// Relational steps (each a message of its own in the reply).
    pub relational_steps: usize,
}

/// A model the prediction endpoint can serve.
pub trait TrajectoryModel: Send + Sync {
    /// What requests it accepts.
    fn limits(&self) -> ModelLimits;
    /// What a reply to a request of this shape carries, so the server can refuse one
    /// that would not fit its message limit before predicting. The default counts
    /// the samples alone, `[num_samples, n_agents, horizon, 2]`; models that return
    /// relations must add theirs.
    fn reply_size(&self, n_agents: usize, num_samples: usize, horizon: usize) -> ReplySize {
        ReplySize {
            values: num_samples.saturating_mul(n_agents).saturating_mul(horizon).saturating_mul(2),
            relational_steps: 0,
        }
    }
    /// Predicts `num_samples` futures for every agent. Must be deterministic for a
    /// given request (its seed included).
    fn predict(&self, request: &PredictionRequest) -> Result<Prediction, InferenceError>;
}

/// Extrapolates each agent's last displacement (the simulator's [`ConstantVelocity`]
/// rule); samples add isotropic Gaussian
/// noise growing with the horizon (`noise_std * sqrt(step)` metres), so K > 1
/// samples differ. With `noise_std = 0` every sample is the same straight line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantVelocityModel {
    /// Per-step noise, metres.
    pub noise_std: f32,
    /// The most agents a scene may have.
    pub max_agents: usize,
    /// The longest horizon.
    pub max_horizon: usize,
}

impl Default for ConstantVelocityModel {
    fn default() -> Self {
        Self { noise_std: 0.0, max_agents: 256, max_horizon: 100 }
    }
}

impl TrajectoryModel for ConstantVelocityModel {
    fn limits(&self) -> ModelLimits {
        ModelLimits { history_len: 2, max_agents: self.max_agents, max_horizon: self.max_horizon }
    }

    fn predict(&self, request: &PredictionRequest) -> Result<Prediction, InferenceError> {
        let (n, k, t_f) = (request.n_agents(), request.num_samples(), request.horizon());
        let lines = straight_lines(request);
        let mut rng = ChaCha8Rng::seed_from_u64(request.seed());
        let mut samples = vec![0.0f32; k * n * t_f * 2];
        for sample in 0..k {
            for agent in 0..n {
                for step in 0..t_f {
                    let (nx, ny) = match self.noise_std {
                        0.0 => (0.0, 0.0),
                        std => {
                            let scale = std * ((step + 1) as f32).sqrt();
                            let (a, b) = gaussian_pair(&mut rng);
                            (a * scale, b * scale)
                        }
                    };
                    let at = ((sample * n + agent) * t_f + step) * 2;
                    let point = lines[step * n + agent];
                    samples[at] = point.x as f32 + nx;
                    samples[at + 1] = point.y as f32 + ny;
                }
            }
        }
        Ok(Prediction { samples, relations: Vec::new(), membership_probs: Vec::new() })
    }
}

/// Every agent's last displacement extrapolated over the request's horizon, `[horizon,
/// n_agents]`: the simulator's [`ConstantVelocity`] forecaster, so the endpoint's model and
/// Table VI's "RL (constant velocity)" forecasts are one rule.
fn straight_lines(request: &PredictionRequest) -> Vec<Vec2> {
    let (n, t_h, history) = (request.n_agents(), request.history_len(), request.histories());
    // The request is agent-major `[n, t_h, 2]`; the forecaster reads step-major `[t_h, n]`.
    let at = |t: usize, agent: usize| {
        let i = (agent * t_h + t) * 2;
        Vec2::new(f64::from(history[i]), f64::from(history[i + 1]))
    };
    let positions: Vec<Vec2> = (0..t_h).flat_map(|t| (0..n).map(move |agent| at(t, agent))).collect();
    let visible = vec![true; positions.len()];
    // The forecaster extrapolates steps, never seconds, so the step's length is not read.
    let view =
        HistoryView { positions: &positions, visible: &visible, n_humans: n, history_len: t_h, dt: 0.0, future: &[] };
    let mut lines = vec![Vec2::ZERO; request.horizon() * n];
    ConstantVelocity.forecast(&view, request.horizon(), &mut lines);
    lines
}

/// Two independent standard normal values (Box-Muller).
fn gaussian_pair(rng: &mut ChaCha8Rng) -> (f32, f32) {
    use rand::Rng;
    let u1: f32 = rng.random_range(f32::EPSILON..1.0);
    let u2: f32 = rng.random();
    let radius = (-2.0 * u1.ln()).sqrt();
    let angle = std::f32::consts::TAU * u2;
    (radius * angle.cos(), radius * angle.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: ModelLimits = ModelLimits { history_len: 2, max_agents: 3, max_horizon: 12 };

    fn request(histories: &[Vec<[f32; 2]>], k: u32, horizon: u32) -> Result<PredictionRequest, RequestError> {
        PredictionRequest::new(histories, None, k, horizon, 0, &LIMITS)
    }

    #[test]
    fn bad_requests_name_the_problem() {
        let walk = vec![[0.0, 0.0], [1.0, 0.0]];
        assert_eq!(request(&[], 1, 1), Err(RequestError::NoAgents));
        assert_eq!(request(&vec![walk.clone(); 4], 1, 1), Err(RequestError::TooManyAgents { given: 4, limit: 3 }));
        assert_eq!(
            request(&[walk.clone(), vec![[0.0, 0.0]]], 1, 1),
            Err(RequestError::Ragged { agent: 1, given: 1, expected: 2 })
        );
        assert_eq!(request(&[vec![[0.0, 0.0]]], 1, 1), Err(RequestError::ShortHistory { given: 1, needed: 2 }));
        assert_eq!(
            request(&[vec![[0.0, f32::NAN], [1.0, 0.0]]], 1, 1),
            Err(RequestError::NotFinite { agent: 0, step: 0 })
        );
        assert_eq!(
            request(&[vec![[0.0, 0.0], [f32::INFINITY, 0.0]]], 1, 1),
            Err(RequestError::NotFinite { agent: 0, step: 1 })
        );
        // Steps before the ones read are checked too.
        let long = vec![vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]], vec![[f32::NAN, 0.0], [0.0, 0.0], [1.0, 0.0]]];
        assert_eq!(request(&long, 1, 1), Err(RequestError::NotFinite { agent: 1, step: 0 }));
        assert_eq!(request(std::slice::from_ref(&walk), 0, 1), Err(RequestError::Samples(0)));
        assert_eq!(request(std::slice::from_ref(&walk), 101, 1), Err(RequestError::Samples(101)));
        assert_eq!(request(std::slice::from_ref(&walk), 1, 13), Err(RequestError::Horizon { given: 13, limit: 12 }));
        assert_eq!(request(std::slice::from_ref(&walk), 1, 0), Err(RequestError::Horizon { given: 0, limit: 12 }));
        let types = PredictionRequest::new(&[walk], Some(vec![0, 1]), 1, 1, 0, &LIMITS);
        assert_eq!(types, Err(RequestError::AgentTypes { given: 2, agents: 1 }));
    }

    #[test]
    fn only_the_last_history_steps_are_read() {
        let long = vec![[9.0, 9.0], [0.0, 0.0], [1.0, 2.0]];
        let request = request(&[long], 1, 1).unwrap();
        assert_eq!(request.histories(), &[0.0, 0.0, 1.0, 2.0]);
    }

    #[test]
    fn constant_velocity_extends_the_last_step() {
        let model = ConstantVelocityModel::default();
        let request = PredictionRequest::new(
            &[vec![[0.0, 0.0], [1.0, 0.5]], vec![[3.0, 3.0], [3.0, 3.0]]],
            None,
            2,
            3,
            7,
            &model.limits(),
        )
        .unwrap();
        let prediction = model.predict(&request).unwrap();
        let expected_one = [2.0, 1.0, 3.0, 1.5, 4.0, 2.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0];
        assert_eq!(prediction.samples.len(), 2 * 2 * 3 * 2);
        assert_eq!(&prediction.samples[..12], &expected_one);
        assert_eq!(&prediction.samples[12..], &expected_one, "no noise: every sample is the same");
        assert!(prediction.relations.is_empty());
    }

    #[test]
    fn noisy_samples_differ_but_repeat_for_a_seed() {
        let model = ConstantVelocityModel { noise_std: 0.1, ..ConstantVelocityModel::default() };
        let histories = [vec![[0.0, 0.0], [1.0, 0.0]]];
        let request = PredictionRequest::new(&histories, None, 2, 4, 3, &model.limits()).unwrap();
        let first = model.predict(&request).unwrap();
        assert_ne!(&first.samples[..8], &first.samples[8..]);
        assert_eq!(first, model.predict(&request).unwrap());
    }
}
