//! Pluggable trajectory predictors for the environment's observation and the
//! prediction-proximity reward (paper Section V, r_pred_h), with a constant-velocity one.
//!
//! The learned relational predictor (Section IV) plugs in later through [`Predictor`](crate::sim::predictor::Predictor).

use super::geometry::Vec2;

/// The observed history of every human slot, oldest step first.
#[derive(Debug, Clone, Copy)]
pub struct HistoryView<'a> {
    /// Positions, `[history_len, n_humans]` row-major.
    pub positions: &'a [Vec2],
    /// Whether each position was within sensor range, same shape.
    pub visible: &'a [bool],
    /// Human slots per step.
    pub n_humans: usize,
    /// Steps of history.
    pub history_len: usize,
    /// Seconds between history steps.
    pub dt: f64,
}

/// Predicts future positions of humans from their observed history.
///
/// Implementations must be deterministic and must write every slot of `out`
/// (`[horizon, n_humans]` row-major); a slot not visible at the last history step
/// may hold anything, since callers mask it.
pub trait Predictor: Send + Sync {
    /// Fills `out` with positions 1..=`horizon` steps ahead.
    fn predict(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]);
}

/// Extrapolates each human's last observed displacement (zero when only one
/// position was seen): the paper's "RL (constant velocity)" predictor.
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantVelocity;

impl Predictor for ConstantVelocity {
    fn predict(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]) {
        let n = history.n_humans;
        assert_eq!(out.len(), horizon * n, "out must be [horizon, n_humans]");
        assert!(history.history_len >= 1, "a history has at least one step");
        let last_row = (history.history_len - 1) * n;
        for i in 0..n {
            let last = history.positions[last_row + i];
            let step = match history.history_len >= 2 && history.visible[last_row - n + i] {
                true => last - history.positions[last_row - n + i],
                false => Vec2::ZERO,
            };
            for k in 0..horizon {
                out[k * n + i] = last + (k + 1) as f64 * step;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_extrapolates_the_last_step() {
        // Two humans, three steps: human 0 walks +x 0.25 per step, human 1 stands.
        let positions = [
            Vec2::new(0.0, 0.0),
            Vec2::new(5.0, 5.0),
            Vec2::new(0.25, 0.0),
            Vec2::new(5.0, 5.0),
            Vec2::new(0.5, 0.0),
            Vec2::new(5.0, 5.0),
        ];
        let visible = [true; 6];
        let view = HistoryView { positions: &positions, visible: &visible, n_humans: 2, history_len: 3, dt: 0.25 };
        let mut out = vec![Vec2::ZERO; 4];
        ConstantVelocity.predict(&view, 2, &mut out);
        assert_eq!(out, vec![Vec2::new(0.75, 0.0), Vec2::new(5.0, 5.0), Vec2::new(1.0, 0.0), Vec2::new(5.0, 5.0)]);
    }

    #[test]
    fn newly_seen_human_is_predicted_to_stand() {
        let positions = [Vec2::new(9.0, 9.0), Vec2::new(1.0, 1.0)];
        let visible = [false, true];
        let view = HistoryView { positions: &positions, visible: &visible, n_humans: 1, history_len: 2, dt: 0.25 };
        let mut out = vec![Vec2::ZERO; 3];
        ConstantVelocity.predict(&view, 3, &mut out);
        assert!(out.iter().all(|p| *p == Vec2::new(1.0, 1.0)));
    }
}
