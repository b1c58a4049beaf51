//! Forecasts of the humans' next positions for the environment's observation and the
//! prediction-proximity reward (paper Section V, r_pred_h; Table VI's prediction rows).
//!
//! [`Forecaster`] is the seam: the environment hands it the observed history (and, to a
//! forecaster that asks for it, the true future, which the environment knows because the
//! humans never see the robot) and reads back positions 1..=H steps ahead. Built in here:
//! [`Standing`] (no prediction: every human stays where it is), [`ConstantVelocity`] and
//! [`Oracle`]; the learned relational predictor of Section IV plugs in from `nav/`.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::geometry::Vec2;
use crate::job::ArtifactRef;

/// Which forecaster an environment uses (a config's `forecast: {kind: ...}`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ForecastSource {
    /// No prediction (Table VI's "RL (no prediction)"): the forecast is the current
    /// position; the prediction reward is off (see [`ForecastSource::predicts`]).
    None,
    /// The last observed displacement extrapolated: "RL (constant velocity)".
    #[default]
    ConstantVelocity,
    /// The true future positions: Table VI's "Oracle".
    Oracle,
    /// A trained relational predictor (Section IV): a `predict.train` checkpoint,
    /// `{run: ID, artifact: checkpoint.best.bpk}` or a file; built by `nav/`.
    Learned {
        /// The predictor's checkpoint.
        checkpoint: ArtifactRef,
    },
}

impl ForecastSource {
    /// Whether the source says anything about the future; without it r_pred_h is dropped,
    /// as the paper's RL without prediction has no prediction reward.
    pub fn predicts(&self) -> bool {
        *self != Self::None
    }

    /// The built-in forecaster; `None` for a learned one (the simulator knows no network).
    pub fn builtin(&self) -> Option<Arc<dyn Forecaster>> {
        match self {
            Self::None => Some(Arc::new(Standing)),
            Self::ConstantVelocity => Some(Arc::new(ConstantVelocity)),
            Self::Oracle => Some(Arc::new(Oracle)),
            Self::Learned { .. } => None,
        }
    }
}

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
    /// The true positions 1..=H steps ahead, `[H, n_humans]`, when the forecaster asked
    /// for them ([`Forecaster::needs_future`]); empty otherwise.
    pub future: &'a [Vec2],
}

/// Forecasts future positions of humans from their observed history.
///
/// Implementations must be deterministic and must write every slot of `out`
/// (`[horizon, n_humans]` row-major); a slot not visible at the last history step
/// may hold anything, since callers mask it.
pub trait Forecaster: Send + Sync {
    /// Fills `out` with positions 1..=`horizon` steps ahead.
    fn forecast(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]);

    /// Whether the environment must simulate the true future for [`HistoryView::future`]
    /// (only the oracle does; it costs one more crowd step per step).
    fn needs_future(&self) -> bool {
        false
    }
}

/// Every human stays at its last observed position: no prediction.
#[derive(Debug, Clone, Copy, Default)]
pub struct Standing;

impl Forecaster for Standing {
    fn forecast(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]) {
        let n = history.n_humans;
        assert_eq!(out.len(), horizon * n, "out must be [horizon, n_humans]");
        assert!(history.history_len >= 1, "a history has at least one step");
        let last = &history.positions[(history.history_len - 1) * n..][..n];
        for row in out.chunks_exact_mut(n.max(1)).take(horizon) {
            row.copy_from_slice(last);
        }
    }
}

/// Extrapolates each human's last observed displacement (zero when only one
/// position was seen): the paper's "RL (constant velocity)" forecaster.
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantVelocity;

impl Forecaster for ConstantVelocity {
    fn forecast(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]) {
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

/// The true future: what the humans will do, since they never react to the robot.
#[derive(Debug, Clone, Copy, Default)]
pub struct Oracle;

impl Forecaster for Oracle {
    fn forecast(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]) {
        assert_eq!(out.len(), horizon * history.n_humans, "out must be [horizon, n_humans]");
        assert_eq!(history.future.len(), out.len(), "the environment simulates the future the oracle asks for");
        out.copy_from_slice(history.future);
    }

    fn needs_future(&self) -> bool {
        true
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
        let view = HistoryView {
            positions: &positions,
            visible: &visible,
            n_humans: 2,
            history_len: 3,
            dt: 0.25,
            future: &[],
        };
        let mut out = vec![Vec2::ZERO; 4];
        ConstantVelocity.forecast(&view, 2, &mut out);
        assert_eq!(out, vec![Vec2::new(0.75, 0.0), Vec2::new(5.0, 5.0), Vec2::new(1.0, 0.0), Vec2::new(5.0, 5.0)]);
    }

    #[test]
    fn newly_seen_human_is_predicted_to_stand() {
        let positions = [Vec2::new(9.0, 9.0), Vec2::new(1.0, 1.0)];
        let visible = [false, true];
        let view = HistoryView {
            positions: &positions,
            visible: &visible,
            n_humans: 1,
            history_len: 2,
            dt: 0.25,
            future: &[],
        };
        let mut out = vec![Vec2::ZERO; 3];
        ConstantVelocity.forecast(&view, 3, &mut out);
        assert!(out.iter().all(|p| *p == Vec2::new(1.0, 1.0)));
    }
}
