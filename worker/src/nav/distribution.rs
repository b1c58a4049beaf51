//! The policy's action distribution: a diagonal Gaussian with a state-independent log-std.
//! Section V "Policy and Value Estimation" (pi(a_t | s_t)); the Gaussian form is CrowdNav++'s (RL.md).
//!
//! Each function exists on burn tensors (PPO's update, differentiable) and on plain
//! `f64` (the rollout, which samples on the host). Log-probabilities are summed over
//! the action dimensions.

use burn::tensor::Tensor;

/// ln(2 pi).
pub const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// log N(action | mean, diag(exp(log_std))^2), summed over the action dimensions.
///
/// # Shapes
/// - `action`, `mean`: `[rows, a]`; `log_std`: `[a]`
/// - output: `[rows]`
pub fn log_prob(action: Tensor<2>, mean: Tensor<2>, log_std: Tensor<1>) -> Tensor<1> {
    let [rows, _] = action.dims();
    let log_std = log_std.unsqueeze_dim::<2>(0); // [1, a]
    let z = (action - mean) / log_std.clone().exp(); // [rows, a]
    let per_dim = (z.clone() * z).mul_scalar(-0.5) - log_std - 0.5 * LN_2PI; // [rows, a]
    per_dim.sum_dim(1).reshape([rows]) // [rows]
}

/// The entropy of the Gaussian, `sum_d (0.5 + 0.5 ln(2 pi) + log_std_d)`: the same for
/// every state, since the log-std does not depend on it.
///
/// # Shapes
/// - `log_std`: `[a]` -> `[1]`
pub fn entropy(log_std: Tensor<1>) -> Tensor<1> {
    let a = log_std.dims()[0];
    log_std.sum().add_scalar(a as f64 * 0.5 * (1.0 + LN_2PI))
}

/// [`log_prob`] of one action on the host.
pub fn log_prob_f64<const A: usize>(action: &[f64; A], mean: &[f64; A], log_std: &[f64; A]) -> f64 {
    (0..A)
        .map(|d| {
            let z = (action[d] - mean[d]) / log_std[d].exp();
            -0.5 * z * z - log_std[d] - 0.5 * LN_2PI
        })
        .sum()
}

/// [`entropy`] on the host.
#[cfg(test)]
pub fn entropy_f64<const A: usize>(log_std: &[f64; A]) -> f64 {
    log_std.iter().map(|s| 0.5 * (1.0 + LN_2PI) + s).sum()
}

/// A sample `mean + exp(log_std) * noise` from standard normal `noise` (drawn by the
/// caller, so the rollout's random stream stays its own).
pub fn sample_f64<const A: usize>(mean: &[f64; A], log_std: &[f64; A], noise: &[f64; A]) -> [f64; A] {
    std::array::from_fn(|d| mean[d] + log_std[d].exp() * noise[d])
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;

    use super::*;

    fn close(a: f64, b: f64, tolerance: f64) -> bool {
        (a - b).abs() <= tolerance
    }

    #[test]
    fn log_prob_matches_hand_computed_values() {
        // log N(0 | 0, 1) = -0.5 ln(2 pi) = -0.9189385 per dimension.
        assert!(close(log_prob_f64(&[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0]), -2.0 * 0.918_938_533, 1e-8));
        // N(1 | 0, 1): -0.5 - 0.9189385 = -1.4189385; N(2 | 1, e^2) with log_std 2:
        // z = 1 / e^2 = 0.1353353, -0.5 z^2 - 2 - 0.9189385 = -2.9280961.
        let got = log_prob_f64(&[1.0, 2.0], &[0.0, 1.0], &[0.0, 2.0]);
        assert!(close(got, -1.418_938_533 - 2.928_096_1, 1e-6), "{got}");
        // On tensors: the same two rows.
        let device = Device::flex();
        let action = Tensor::<2>::from_data([[0.0f32, 0.0], [1.0, 2.0]], &device);
        let mean = Tensor::<2>::from_data([[0.0f32, 0.0], [0.0, 1.0]], &device);
        let log_std = Tensor::<1>::from_data([0.0f32, 2.0], &device);
        let got: Vec<f32> = log_prob(action, mean, log_std).into_data().try_to_vec::<f32>().expect("f32");
        // Row 0 under log_std [0, 2]: -0.9189385 + (-2 - 0.9189385).
        assert!(close(f64::from(got[0]), -0.918_938_5 - 2.918_938_5, 1e-5), "{got:?}");
        assert!(close(f64::from(got[1]), -1.418_938_5 - 2.928_096_1, 1e-5), "{got:?}");
    }

    #[test]
    fn entropy_matches_hand_computed_values() {
        // Per dimension 0.5 + 0.5 ln(2 pi) + log_std = 1.4189385 + log_std.
        assert!(close(entropy_f64(&[0.0, 0.0]), 2.837_877_066, 1e-8));
        assert!(close(entropy_f64(&[-1.0, 0.5]), 2.837_877_066 - 0.5, 1e-8));
        let device = Device::flex();
        let got: f32 = entropy(Tensor::<1>::from_data([-1.0f32, 0.5], &device)).into_scalar();
        assert!(close(f64::from(got), 2.337_877_066, 1e-5), "{got}");
    }

    #[test]
    fn samples_have_the_given_mean_and_spread() {
        assert_eq!(sample_f64(&[1.0, -1.0], &[0.0, 2.0_f64.ln()], &[0.5, -1.0]), [1.5, -3.0]);
        // The log-prob of a sample is that of its noise under N(0, 1) minus sum log_std.
        let (mean, log_std, noise) = ([0.3, -0.2], [0.4, -0.7], [1.1, -0.6]);
        let a = sample_f64(&mean, &log_std, &noise);
        let want = log_prob_f64(&noise, &[0.0, 0.0], &[0.0, 0.0]) - 0.4 + 0.7;
        assert!(close(log_prob_f64(&a, &mean, &log_std), want, 1e-12));
    }
}
