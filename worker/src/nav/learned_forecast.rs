//! The trained relational predictor of Section IV as the environment's [`Forecaster`]: the
//! forecasts the navigator observes and the prediction reward r_pred_h reads (Section V).
//!
//! Each call predicts one sample (K = 1; CrowdNav++ feeds its GST's means, RL.md) for the
//! humans visible at the current step, from their last `obs_len` positions; the Gumbel
//! noise of the relations comes from a fixed seed, so a forecast depends only on the
//! history. A human seen for fewer steps than that has its earliest position inside the
//! window repeated backwards (our choice: it reads as standing until first seen).
//! Invisible slots get their last position, which callers mask.

use std::sync::Arc;

use crate::job::{JobContext, JobError};
use crate::predict::inference::{PredictionRequest, TrajectoryModel};
use crate::predict::serving::{TrainedModel, load_trained};
use crate::sim::env::EnvConfig;
use crate::sim::forecast::{ForecastSource, Forecaster, HistoryView};
use crate::sim::geometry::Vec2;

/// The seed of every forecast's relation noise.
const FORECAST_SEED: u64 = 0;

/// A trained predictor forecasting the visible humans.
pub struct LearnedForecaster {
    model: TrainedModel,
}

impl std::fmt::Debug for LearnedForecaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedForecaster").field("model", &self.model).finish()
    }
}

impl LearnedForecaster {
    /// `model` forecasting in environments of `env`: it must read at most `env.history_len`
    /// steps and predict at least `env.predict_steps`.
    pub fn new(model: TrainedModel, env: &EnvConfig) -> Result<Self, String> {
        let limits = model.limits();
        if env.history_len < limits.history_len {
            return Err(format!(
                "the predictor reads {} steps, the environment keeps {} (env.history_len)",
                limits.history_len, env.history_len
            ));
        }
        if limits.max_horizon < env.predict_steps {
            return Err(format!(
                "the predictor forecasts {} steps, the environment asks {} (env.predict_steps)",
                limits.max_horizon, env.predict_steps
            ));
        }
        Ok(Self { model })
    }

    /// The visible humans' histories, `[n_visible][obs_len]`, and their slots.
    fn histories(&self, history: &HistoryView<'_>) -> (Vec<Vec<[f32; 2]>>, Vec<usize>) {
        let (n, len) = (history.n_humans, history.history_len);
        let obs = self.model.limits().history_len.min(len);
        let last = (len - 1) * n;
        let slots: Vec<usize> = (0..n).filter(|&i| history.visible[last + i]).collect();
        let tracks = slots
            .iter()
            .map(|&i| {
                let window = len - obs..len;
                let first_seen = window.clone().find(|&t| history.visible[t * n + i]).unwrap_or(len - 1);
                window
                    .map(|t| {
                        let p = history.positions[t.max(first_seen) * n + i];
                        [p.x as f32, p.y as f32]
                    })
                    .collect()
            })
            .collect();
        (tracks, slots)
    }
}

impl Forecaster for LearnedForecaster {
    fn forecast(&self, history: &HistoryView<'_>, horizon: usize, out: &mut [Vec2]) {
        let n = history.n_humans;
        assert_eq!(out.len(), horizon * n, "out must be [horizon, n_humans]");
        let last = (history.history_len - 1) * n;
        for k in 0..horizon {
            out[k * n..(k + 1) * n].copy_from_slice(&history.positions[last..last + n]);
        }
        let (tracks, slots) = self.histories(history);
        if slots.is_empty() || horizon == 0 {
            return;
        }
        let limits = self.model.limits();
        let request = PredictionRequest::new(&tracks, None, 1, horizon as u32, FORECAST_SEED, &limits)
            .unwrap_or_else(|err| panic!("a forecast request within the checked limits was refused: {err}"));
        let samples = self
            .model
            .forecast(&request)
            .unwrap_or_else(|err| panic!("the learned forecaster failed on a checked request: {err}"));
        // samples: [1, n_visible, horizon, 2]
        for (j, &slot) in slots.iter().enumerate() {
            for k in 0..horizon {
                let at = (j * horizon + k) * 2;
                let (x, y) = (samples[at], samples[at + 1]);
                out[k * n + slot] = Vec2::new(f64::from(x), f64::from(y));
            }
        }
    }
}

/// The forecaster `source` names for environments of `env`: a built-in one, or a trained
/// predictor read through `ctx` (a run's artifact or a file).
pub fn forecaster(source: &ForecastSource, env: &EnvConfig, ctx: &JobContext) -> Result<Arc<dyn Forecaster>, JobError> {
    if let Some(builtin) = source.builtin() {
        return Ok(builtin);
    }
    let ForecastSource::Learned { checkpoint } = source else {
        unreachable!("every source but learned is built in");
    };
    let model = load_trained(&ctx.read_input(checkpoint)?).map_err(JobError::from)?;
    let learned = LearnedForecaster::new(model, env).map_err(|err| JobError::Input(format!("forecast: {err}")))?;
    Ok(Arc::new(learned))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::serving::untrained_checkpoint;

    fn model(obs: usize, pred: usize) -> TrainedModel {
        load_trained(&untrained_checkpoint(Preset::Full, obs, pred).expect("encodes")).expect("decodes")
    }

    /// Three humans over 5 steps: 0 seen throughout, 1 first seen at step 3, 2 not seen now.
    fn history() -> (Vec<Vec2>, Vec<bool>) {
        let mut positions = Vec::new();
        let mut visible = Vec::new();
        for t in 0..5 {
            let t = t as f64;
            positions.extend([Vec2::new(0.3 * t, 0.0), Vec2::new(4.0, 0.2 * t), Vec2::new(-3.0, -3.0)]);
            visible.extend([true, 3.0 <= t, t < 2.0]);
        }
        (positions, visible)
    }

    #[test]
    fn visible_humans_get_the_models_forecast_and_others_stand() {
        let env = EnvConfig::default();
        let forecaster = LearnedForecaster::new(model(5, 5), &env).expect("fits the env");
        let (positions, visible) = history();
        let view = HistoryView {
            positions: &positions,
            visible: &visible,
            n_humans: 3,
            history_len: 5,
            dt: 0.25,
            future: &[],
        };
        let (tracks, slots) = forecaster.histories(&view);
        assert_eq!(slots, vec![0, 1]);
        // Human 1, first seen at step 3, stands there before.
        let first_seen = [4.0f32, (0.2f64 * 3.0) as f32];
        assert_eq!(&tracks[1][..4], &[first_seen, first_seen, first_seen, first_seen]);
        assert_eq!(tracks[1][4], [4.0, 0.8]);
        let mut out = vec![Vec2::ZERO; 5 * 3];
        forecaster.forecast(&view, 5, &mut out);
        let request =
            PredictionRequest::new(&tracks, None, 1, 5, FORECAST_SEED, &forecaster.model.limits()).expect("valid");
        let direct = forecaster.model.predict(&request).expect("predicts").samples;
        for (j, slot) in [0usize, 1].into_iter().enumerate() {
            for k in 0..5 {
                let at = (j * 5 + k) * 2;
                let expected = Vec2::new(f64::from(direct[at]), f64::from(direct[at + 1]));
                assert_eq!(out[k * 3 + slot], expected, "slot {slot} step {k}");
            }
        }
        assert!((0..5).all(|k| out[k * 3 + 2] == Vec2::new(-3.0, -3.0)), "an unseen human stands");
        let mut again = vec![Vec2::ZERO; 15];
        forecaster.forecast(&view, 5, &mut again);
        assert_eq!(out, again, "a forecast depends on the history only");
    }

    #[test]
    fn a_predictor_that_does_not_fit_the_environment_is_refused() {
        let env = EnvConfig::default();
        let err = LearnedForecaster::new(model(8, 12), &env).expect_err("reads 8 steps, the env keeps 5");
        assert!(err.contains("env.history_len"), "{err}");
        let err = LearnedForecaster::new(model(5, 2), &env).expect_err("forecasts too few steps");
        assert!(err.contains("env.predict_steps"), "{err}");
    }
}
