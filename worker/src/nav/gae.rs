//! Generalised advantage estimation (Schulman et al. 2016) and returns for PPO over a rollout
//! `[T, n_envs]`, and the whole-batch advantage normalisation of CrowdNav++'s PPO (Section V).
//!
//! `dones[t][e]` means environment `e`'s episode ended after action `t`: the state after it is
//! not bootstrapped (its value counts 0) and the advantage does not flow back across it.
//! Timeouts are treated as terminal too, as CrowdNav++ does (`use_proper_time_limits` off):
//! the environment reports them as `done` like any other end.
//!
//! With `delta_t = r_t + gamma * V(s_{t+1}) * (1 - done_t) - V(s_t)`:
//! `A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}`, `R_t = A_t + V(s_t)`, and
//! `V(s_T)` is the bootstrap value of the state after the last step.

/// Why advantages cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaeError {
    /// gamma or lambda outside [0, 1].
    #[error("{name} = {value} must be within [0, 1]")]
    Coefficient {
        /// `gamma` or `lambda`.
        name: &'static str,
        /// The value given.
        value: f32,
    },
    /// An input or output of the wrong length.
    #[error("{name} has {len} entries, expected {expected}")]
    Shape {
        /// The argument.
        name: &'static str,
        /// Its length.
        len: usize,
        /// `T * n_envs`, or `n_envs` for the bootstrap values.
        expected: usize,
    },
}

/// The rollout GAE reads: flat `[T, n_envs]` slices, time-major.
#[derive(Debug, Clone, Copy)]
pub struct GaeInput<'a> {
    /// Environments per step.
    pub n_envs: usize,
    /// `r_t`, `[T, n_envs]`.
    pub rewards: &'a [f32],
    /// `V(s_t)`, `[T, n_envs]`.
    pub values: &'a [f32],
    /// Episode ended after action `t`, `[T, n_envs]`.
    pub dones: &'a [bool],
    /// `V(s_T)`, the value of the state after the last step, `[n_envs]`.
    pub bootstrap: &'a [f32],
}

impl GaeInput<'_> {
    /// Steps in the rollout, after checking every length.
    fn steps(&self) -> Result<usize, GaeError> {
        let n = self.n_envs;
        let steps = self.rewards.len().checked_div(n).unwrap_or(0);
        check("rewards", self.rewards.len(), steps * n)?;
        check("values", self.values.len(), steps * n)?;
        check("dones", self.dones.len(), steps * n)?;
        check("bootstrap", self.bootstrap.len(), n)?;
        Ok(steps)
    }
}

fn check(name: &'static str, len: usize, expected: usize) -> Result<(), GaeError> {
    if len == expected { Ok(()) } else { Err(GaeError::Shape { name, len, expected }) }
}

/// GAE's coefficients (CrowdNav++: gamma 0.99, lambda 0.95).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gae {
    gamma: f32,
    lambda: f32,
}

impl Gae {
    /// Checks both coefficients are in [0, 1].
    pub fn new(gamma: f32, lambda: f32) -> Result<Self, GaeError> {
        for (name, value) in [("gamma", gamma), ("lambda", lambda)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(GaeError::Coefficient { name, value });
            }
        }
        Ok(Self { gamma, lambda })
    }

    /// The discount.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// The trace decay.
    pub fn lambda(&self) -> f32 {
        self.lambda
    }

    /// Writes `A_t` into `advantages` and `R_t = A_t + V(s_t)` into `returns`, both `[T, n_envs]`.
    pub fn compute(&self, input: &GaeInput<'_>, advantages: &mut [f32], returns: &mut [f32]) -> Result<(), GaeError> {
        let steps = input.steps()?;
        let n = input.n_envs;
        check("advantages", advantages.len(), steps * n)?;
        check("returns", returns.len(), steps * n)?;
        for env in 0..n {
            self.compute_env(input, env, steps, advantages);
        }
        for ((ret, adv), value) in returns.iter_mut().zip(advantages.iter()).zip(input.values) {
            *ret = adv + value;
        }
        Ok(())
    }

    /// One environment's column, backwards in time (accumulated in f64).
    fn compute_env(&self, input: &GaeInput<'_>, env: usize, steps: usize, advantages: &mut [f32]) {
        let n = input.n_envs;
        let (gamma, lambda) = (f64::from(self.gamma), f64::from(self.lambda));
        let mut next_value = f64::from(input.bootstrap[env]);
        let mut next_advantage = 0.0f64;
        for t in (0..steps).rev() {
            let i = t * n + env;
            let live = if input.dones[i] { 0.0 } else { 1.0 };
            let value = f64::from(input.values[i]);
            let delta = f64::from(input.rewards[i]) + gamma * next_value * live - value;
            next_advantage = delta + gamma * lambda * live * next_advantage;
            advantages[i] = next_advantage as f32;
            next_value = value;
        }
    }
}

/// Normalises `advantages` in place over the whole batch to mean 0 and standard deviation 1:
/// `(A - mean) / (std + 1e-5)`, std with Bessel's correction as `torch.std`.
///
/// CrowdNav++'s convention (its PPO normalises the whole `T x n_envs` batch once per update);
/// CleanRL normalises each minibatch instead. A single advantage is only centred.
pub fn normalize_advantages(advantages: &mut [f32]) {
    const EPS: f64 = 1e-5;
    let n = advantages.len();
    if n == 0 {
        return;
    }
    let mean = advantages.iter().map(|&a| f64::from(a)).sum::<f64>() / n as f64;
    let squares = advantages.iter().map(|&a| (f64::from(a) - mean).powi(2)).sum::<f64>();
    let std = if n > 1 { (squares / (n - 1) as f64).sqrt() } else { 0.0 };
    for a in advantages.iter_mut() {
        *a = ((f64::from(*a) - mean) / (std + EPS)) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(gae: Gae, input: GaeInput<'_>) -> (Vec<f32>, Vec<f32>) {
        let mut advantages = vec![0.0; input.rewards.len()];
        let mut returns = vec![0.0; input.rewards.len()];
        gae.compute(&input, &mut advantages, &mut returns).unwrap();
        (advantages, returns)
    }

    fn close(got: &[f32], want: &[f64]) {
        assert_eq!(got.len(), want.len());
        for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
            assert!((f64::from(g) - w).abs() < 1e-5, "entry {i}: {g} vs {w} ({got:?})");
        }
    }

    #[test]
    fn hand_computed_with_an_episode_end_inside_the_rollout() {
        // One env, T = 3, gamma 0.9, lambda 0.5; the episode ends after action 1.
        let input = GaeInput {
            n_envs: 1,
            rewards: &[1.0, 2.0, 3.0],
            values: &[0.5, 1.0, 2.0],
            dones: &[false, true, false],
            bootstrap: &[4.0],
        };
        let (adv, ret) = run(Gae::new(0.9, 0.5).unwrap(), input);
        // t=2: delta = 3 + 0.9*4 - 2 = 4.6, A = 4.6.
        // t=1: done, delta = 2 - 1 = 1, A = 1 (nothing flows back from t=2).
        // t=0: delta = 1 + 0.9*1.0 - 0.5 = 1.4, A = 1.4 + 0.45*1 = 1.85.
        close(&adv, &[1.85, 1.0, 4.6]);
        close(&ret, &[2.35, 2.0, 6.6]);
    }

    #[test]
    fn environments_are_independent_columns() {
        // Two envs interleaved time-major; env 1 ends at the last step (its bootstrap unused).
        let input = GaeInput {
            n_envs: 2,
            rewards: &[1.0, 0.0, 1.0, 5.0],
            values: &[0.0, 1.0, 0.0, 2.0],
            dones: &[false, false, false, true],
            bootstrap: &[10.0, 100.0],
        };
        let (adv, _) = run(Gae::new(0.5, 1.0).unwrap(), input);
        // env 0: t=1: 1 + 5 - 0 = 6; t=0: 1 + 0 - 0 + 0.5*6 = 4.
        // env 1: t=1: 5 - 2 = 3; t=0: 0 + 0.5*2 - 1 + 0.5*3 = 1.5.
        close(&adv, &[4.0, 1.5, 6.0, 3.0]);
    }

    #[test]
    fn lambda_one_gives_the_discounted_return_minus_the_value() {
        let (rewards, values) = ([1.0f32, -2.0, 0.5, 3.0], [0.3f32, -0.7, 1.1, 0.2]);
        let input = GaeInput { n_envs: 1, rewards: &rewards, values: &values, dones: &[false; 4], bootstrap: &[2.0] };
        let gamma = 0.9f64;
        let (adv, ret) = run(Gae::new(0.9, 1.0).unwrap(), input);
        let mut discounted = [0.0f64; 4];
        let mut next = 2.0f64;
        for t in (0..4).rev() {
            next = f64::from(rewards[t]) + gamma * next;
            discounted[t] = next;
        }
        let want: Vec<f64> = (0..4).map(|t| discounted[t] - f64::from(values[t])).collect();
        close(&adv, &want);
        close(&ret, &discounted);
    }

    #[test]
    fn lambda_zero_gives_the_td_error() {
        let (rewards, values) = ([1.0f32, -2.0, 0.5], [0.3f32, -0.7, 1.1]);
        let dones = [false, true, false];
        let input = GaeInput { n_envs: 1, rewards: &rewards, values: &values, dones: &dones, bootstrap: &[2.0] };
        let (adv, _) = run(Gae::new(0.9, 0.0).unwrap(), input);
        close(&adv, &[1.0 + 0.9 * -0.7 - 0.3, -2.0 + 0.7, 0.5 + 0.9 * 2.0 - 1.1]);
    }

    #[test]
    fn gamma_zero_gives_reward_minus_value() {
        let input = GaeInput {
            n_envs: 1,
            rewards: &[1.0, 2.0],
            values: &[0.5, 0.25],
            dones: &[false, false],
            bootstrap: &[9.0],
        };
        let (adv, ret) = run(Gae::new(0.0, 0.95).unwrap(), input);
        close(&adv, &[0.5, 1.75]);
        close(&ret, &[1.0, 2.0]);
    }

    #[test]
    fn bad_coefficients_and_shapes_are_errors() {
        assert_eq!(Gae::new(1.5, 0.9), Err(GaeError::Coefficient { name: "gamma", value: 1.5 }));
        assert!(matches!(Gae::new(0.9, f32::NAN), Err(GaeError::Coefficient { name: "lambda", .. })));
        let gae = Gae::new(0.99, 0.95).unwrap();
        let input =
            GaeInput { n_envs: 2, rewards: &[1.0; 4], values: &[0.0; 4], dones: &[false; 3], bootstrap: &[0.0; 2] };
        let (mut adv, mut ret) = (vec![0.0; 4], vec![0.0; 4]);
        let err = gae.compute(&input, &mut adv, &mut ret).unwrap_err();
        assert_eq!(err, GaeError::Shape { name: "dones", len: 3, expected: 4 });
        let input = GaeInput { dones: &[false; 4], bootstrap: &[0.0], ..input };
        let err = gae.compute(&input, &mut adv, &mut ret).unwrap_err();
        assert_eq!(err, GaeError::Shape { name: "bootstrap", len: 1, expected: 2 });
        let input = GaeInput { rewards: &[1.0; 5], ..input };
        assert!(matches!(gae.compute(&input, &mut adv, &mut ret), Err(GaeError::Shape { name: "rewards", .. })));
    }

    #[test]
    fn normalisation_over_the_whole_batch() {
        let mut advantages = [1.0f32, 2.0, 3.0, 4.0];
        normalize_advantages(&mut advantages);
        // mean 2.5, unbiased std sqrt(5/3).
        let std = (5.0f64 / 3.0).sqrt() + 1e-5;
        close(&advantages, &[-1.5 / std, -0.5 / std, 0.5 / std, 1.5 / std]);
        let mut single = [3.0f32];
        normalize_advantages(&mut single);
        assert_eq!(single, [0.0]);
        let mut same = [2.0f32; 3];
        normalize_advantages(&mut same);
        assert_eq!(same, [0.0; 3]);
        normalize_advantages(&mut []);
    }
}
