//! minADE_K / minFDE_K of sampled futures: per agent (the paper's metric), Social-GAN's joint variant, and error vs horizon.
//! It implements the evaluation metrics of the paper's Section VI-B (Tables I-V, Fig. 8b).
//!
//! The paper's numbers follow its baselines (EigenTrajectory, GroupNet, MID): for
//! each agent separately take the minimum over the K samples, then average over
//! agents, so an agent's ADE and FDE minima may come from different samples
//! (NOTES.md section 2). Social-GAN's *joint* (scene-level) variant picks, per
//! scene, the one sample with the smallest summed error over the scene's agents;
//! it is stricter and is reported under its own name, never as minADE.
//!
//! Error vs horizon: for `h = 1..=pred_len`, `min_ade_by_horizon[h - 1]` is the
//! per-agent minADE over the first `h` predicted steps and `min_fde_by_horizon[h - 1]`
//! the per-agent minimum displacement at step `h`.
//!
//! Distances are Euclidean in whatever frame samples and truth share; the batch
//! normalisation (a translation and a rotation) leaves them unchanged, so
//! normalised batches can be scored as they are.

/// The shapes of one scored batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScoreShape {
    /// Windows in the batch.
    pub batch_size: usize,
    /// Samples per agent, K.
    pub n_samples: usize,
    /// Agent rows per window, padding included.
    pub max_agents: usize,
    /// Predicted steps per sample.
    pub pred_len: usize,
    /// Frames per agent in the truth buffer (`pred_len` for a future-only buffer,
    /// `obs_len + pred_len` for a whole batch); its last `pred_len` are the future.
    pub truth_frames: usize,
}

/// Sums of errors over scored agents and scenes; [`MetricAccumulator::summary`]
/// turns them into means. Accumulate several batches, or keep one accumulator
/// per subset (overall, difficult).
#[derive(Debug, Clone, PartialEq)]
pub struct MetricAccumulator {
    pred_len: usize,
    n_agents: usize,
    n_scenes: usize,
    ade_sum: f64,
    fde_sum: f64,
    joint_ade_sum: f64,
    joint_fde_sum: f64,
    ade_by_horizon_sum: Vec<f64>,
    fde_by_horizon_sum: Vec<f64>,
    // Scratch reused across scenes: per-sample scene sums, per-step distances and their running sums.
    sample_ade: Vec<f64>,
    sample_fde: Vec<f64>,
    distances: Vec<f64>,
    cumulative: Vec<f64>,
}

/// Means over everything an accumulator saw.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricSummary {
    /// Per-agent minADE_K: mean over agents of the minimum over samples of the
    /// mean displacement over the predicted steps.
    pub min_ade: f64,
    /// Per-agent minFDE_K: mean over agents of the minimum over samples of the
    /// final displacement.
    pub min_fde: f64,
    /// Social-GAN's joint (scene-level) minADE_K: per scene the sample with the
    /// smallest summed ADE over its agents, then the mean over all agents.
    pub joint_min_ade: f64,
    /// Social-GAN's joint (scene-level) minFDE_K, the same for the final step.
    pub joint_min_fde: f64,
    /// Per-agent minADE_K over the first `h` steps, `[pred_len]`, index `h - 1`.
    pub min_ade_by_horizon: Vec<f64>,
    /// Per-agent minimum displacement at step `h`, `[pred_len]`, index `h - 1`.
    pub min_fde_by_horizon: Vec<f64>,
    /// Agents scored.
    pub n_agents: usize,
    /// Scenes (windows) scored.
    pub n_scenes: usize,
}

impl MetricAccumulator {
    /// An empty accumulator for futures of `pred_len` steps.
    ///
    /// # Panics
    /// If `pred_len` is 0.
    pub fn new(pred_len: usize) -> Self {
        assert!(0 < pred_len, "pred_len must be positive");
        Self {
            pred_len,
            n_agents: 0,
            n_scenes: 0,
            ade_sum: 0.0,
            fde_sum: 0.0,
            joint_ade_sum: 0.0,
            joint_fde_sum: 0.0,
            ade_by_horizon_sum: vec![0.0; pred_len],
            fde_by_horizon_sum: vec![0.0; pred_len],
            sample_ade: Vec::new(),
            sample_fde: Vec::new(),
            distances: Vec::new(),
            cumulative: Vec::new(),
        }
    }

    /// Scores one scene of `n_agents` agents.
    ///
    /// # Shapes
    /// - `samples`: `[n_samples, n_agents, pred_len, 2]`
    /// - `truth`: `[n_agents, truth_frames, 2]`, the last `pred_len` frames are the future
    ///
    /// # Panics
    /// If the buffers do not have these shapes, `n_samples` is 0 or
    /// `truth_frames < pred_len`.
    #[cfg(test)]
    pub fn add_scene(
        &mut self,
        samples: &[f32],
        truth: &[f32],
        n_samples: usize,
        n_agents: usize,
        truth_frames: usize,
    ) {
        let pred_len = self.pred_len;
        assert_eq!(
            samples.len(),
            n_samples * n_agents * pred_len * 2,
            "samples must be [n_samples, n_agents, pred_len, 2]"
        );
        assert_eq!(truth.len(), n_agents * truth_frames * 2, "truth must be [n_agents, truth_frames, 2]");
        let shape = ScoreShape { batch_size: 1, n_samples, max_agents: n_agents, pred_len, truth_frames };
        self.score_window(samples, truth, &shape, n_agents);
    }

    /// Scores every window of a padded batch; agents whose mask is 0 are skipped.
    ///
    /// # Shapes
    /// - `samples`: `[batch_size, n_samples, max_agents, pred_len, 2]`
    /// - `truth`: `[batch_size, max_agents, truth_frames, 2]`
    /// - `mask`: `[batch_size, max_agents]`, real agents first (as [`crate::predict::data::Batch`] lays them out)
    ///
    /// # Panics
    /// If the buffers do not have these shapes or `shape.pred_len` differs from the accumulator's.
    pub fn add_batch(&mut self, samples: &[f32], truth: &[f32], mask: &[f32], shape: &ScoreShape) {
        self.add_batch_filtered(samples, truth, mask, shape, |_| true);
    }

    /// Like [`MetricAccumulator::add_batch`] but scores only the windows `b` with
    /// `selected[b]` (e.g. the difficult ones), `[batch_size]`.
    pub fn add_batch_selected(
        &mut self,
        samples: &[f32],
        truth: &[f32],
        mask: &[f32],
        shape: &ScoreShape,
        selected: &[bool],
    ) {
        assert_eq!(selected.len(), shape.batch_size, "selected must be [batch_size]");
        self.add_batch_filtered(samples, truth, mask, shape, |b| selected[b]);
    }

    fn add_batch_filtered(
        &mut self,
        samples: &[f32],
        truth: &[f32],
        mask: &[f32],
        shape: &ScoreShape,
        keep: impl Fn(usize) -> bool,
    ) {
        let ScoreShape { batch_size, n_samples, max_agents, pred_len, truth_frames } = *shape;
        assert_eq!(pred_len, self.pred_len, "shape.pred_len differs from the accumulator's");
        assert_eq!(
            samples.len(),
            batch_size * n_samples * max_agents * pred_len * 2,
            "samples must be [batch_size, n_samples, max_agents, pred_len, 2]"
        );
        assert_eq!(
            truth.len(),
            batch_size * max_agents * truth_frames * 2,
            "truth must be [batch_size, max_agents, truth_frames, 2]"
        );
        assert_eq!(mask.len(), batch_size * max_agents, "mask must be [batch_size, max_agents]");
        for b in 0..batch_size {
            if !keep(b) {
                continue;
            }
            let row = &mask[b * max_agents..(b + 1) * max_agents];
            let n_agents = row.iter().take_while(|&&m| 0.5 < m).count();
            assert!(row[n_agents..].iter().all(|&m| m <= 0.5), "mask of window {b} must list real agents first");
            if n_agents == 0 {
                continue;
            }
            let samples_b =
                &samples[b * n_samples * max_agents * pred_len * 2..(b + 1) * n_samples * max_agents * pred_len * 2];
            let truth_b = &truth[b * max_agents * truth_frames * 2..(b + 1) * max_agents * truth_frames * 2];
            self.score_window(samples_b, truth_b, shape, n_agents);
        }
    }

    /// Scores the first `n_agents` agent rows of one window whose buffers have
    /// `shape.max_agents` agent rows.
    fn score_window(&mut self, samples: &[f32], truth: &[f32], shape: &ScoreShape, n_agents: usize) {
        let ScoreShape { n_samples, max_agents, pred_len, truth_frames, .. } = *shape;
        assert!(0 < n_samples, "n_samples must be positive");
        assert!(pred_len <= truth_frames, "truth_frames must be at least pred_len");
        if n_agents == 0 {
            return;
        }
        reset(&mut self.sample_ade, n_samples);
        reset(&mut self.sample_fde, n_samples);
        reset(&mut self.distances, n_samples * pred_len);
        reset(&mut self.cumulative, n_samples * pred_len);
        let future_start = truth_frames - pred_len;
        for agent in 0..n_agents {
            let truth_agent = &truth[(agent * truth_frames + future_start) * 2..(agent + 1) * truth_frames * 2];
            // distances[k, t] = |sample_k(t) - truth(t)|; cumulative[k, t] = sum over steps 0..=t.
            for k in 0..n_samples {
                let at = (k * max_agents + agent) * pred_len * 2;
                let sample = &samples[at..at + pred_len * 2];
                let mut running = 0.0;
                for t in 0..pred_len {
                    let dx = f64::from(sample[t * 2]) - f64::from(truth_agent[t * 2]);
                    let dy = f64::from(sample[t * 2 + 1]) - f64::from(truth_agent[t * 2 + 1]);
                    let distance = dx.hypot(dy);
                    running += distance;
                    self.distances[k * pred_len + t] = distance;
                    self.cumulative[k * pred_len + t] = running;
                }
                self.sample_ade[k] += running / pred_len as f64;
                self.sample_fde[k] += self.distances[k * pred_len + pred_len - 1];
            }
            // Per-agent minima over samples, for every horizon; the last is minADE / minFDE.
            for t in 0..pred_len {
                let mut best_ade = f64::INFINITY;
                let mut best_distance = f64::INFINITY;
                for k in 0..n_samples {
                    best_ade = best_ade.min(self.cumulative[k * pred_len + t] / (t + 1) as f64);
                    best_distance = best_distance.min(self.distances[k * pred_len + t]);
                }
                self.ade_by_horizon_sum[t] += best_ade;
                self.fde_by_horizon_sum[t] += best_distance;
                if t == pred_len - 1 {
                    self.ade_sum += best_ade;
                    self.fde_sum += best_distance;
                }
            }
        }
        // Social-GAN: the sample with the smallest error summed over the scene's agents.
        self.joint_ade_sum += self.sample_ade.iter().copied().fold(f64::INFINITY, f64::min);
        self.joint_fde_sum += self.sample_fde.iter().copied().fold(f64::INFINITY, f64::min);
        self.n_agents += n_agents;
        self.n_scenes += 1;
    }

    /// The means so far; all NaN when nothing was scored.
    pub fn summary(&self) -> MetricSummary {
        let per_agent = |sum: f64| sum / self.n_agents as f64;
        MetricSummary {
            min_ade: per_agent(self.ade_sum),
            min_fde: per_agent(self.fde_sum),
            joint_min_ade: per_agent(self.joint_ade_sum),
            joint_min_fde: per_agent(self.joint_fde_sum),
            min_ade_by_horizon: self.ade_by_horizon_sum.iter().map(|&sum| per_agent(sum)).collect(),
            min_fde_by_horizon: self.fde_by_horizon_sum.iter().map(|&sum| per_agent(sum)).collect(),
            n_agents: self.n_agents,
            n_scenes: self.n_scenes,
        }
    }
}

fn reset(buffer: &mut Vec<f64>, len: usize) {
    buffer.clear();
    buffer.resize(len, 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two agents, K = 2, two steps; truth A at the origin, B at (10, 0).
    /// Per sample and agent the displacements (step 1, step 2) are:
    /// sample 0: A (5, 0), B (3, 0); sample 1: A (0, 1), B (2, 6).
    fn scene() -> (Vec<f32>, Vec<f32>) {
        let truth = vec![0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 10.0, 0.0];
        #[rustfmt::skip]
        let samples = vec![
            3.0, 4.0, 0.0, 0.0,    10.0, 3.0, 10.0, 0.0, // sample 0: A, B
            0.0, 0.0, 0.0, 1.0,    10.0, 2.0, 10.0, 6.0, // sample 1: A, B
        ];
        (samples, truth)
    }

    fn check(summary: &MetricSummary, expect: [f64; 4], by_horizon: (&[f64], &[f64]), counts: (usize, usize)) {
        let got = [summary.min_ade, summary.min_fde, summary.joint_min_ade, summary.joint_min_fde];
        for (name, (g, e)) in
            ["min_ade", "min_fde", "joint_min_ade", "joint_min_fde"].iter().zip(got.iter().zip(expect))
        {
            assert!((g - e).abs() < 1e-9, "{name}: {g} vs {e}");
        }
        for (g, e) in summary.min_ade_by_horizon.iter().zip(by_horizon.0) {
            assert!((g - e).abs() < 1e-9, "min_ade_by_horizon {:?} vs {:?}", summary.min_ade_by_horizon, by_horizon.0);
        }
        for (g, e) in summary.min_fde_by_horizon.iter().zip(by_horizon.1) {
            assert!((g - e).abs() < 1e-9, "min_fde_by_horizon {:?} vs {:?}", summary.min_fde_by_horizon, by_horizon.1);
        }
        assert_eq!((summary.n_agents, summary.n_scenes), counts);
    }

    #[test]
    fn it_takes_the_minimum_per_agent_and_jointly_per_scene() {
        let (samples, truth) = scene();
        let mut acc = MetricAccumulator::new(2);
        acc.add_scene(&samples, &truth, 2, 2, 2);
        // Per agent: A min ADE(2.5, 0.5) = 0.5 and min FDE(0, 1) = 0 from different
        // samples; B min ADE(1.5, 4) = 1.5, min FDE(0, 6) = 0.
        // Joint: sample 0 sums ADE 2.5 + 1.5 = 4, FDE 0; sample 1 sums 4.5 and 7.
        // Horizon 1: A min(5, 0) = 0, B min(3, 2) = 2.
        check(&acc.summary(), [1.0, 0.0, 2.0, 0.0], (&[1.0, 1.0], &[1.0, 0.0]), (2, 1));
    }

    #[test]
    fn it_skips_padding_and_reads_the_future_after_the_observed_frames() {
        let (scene_samples, scene_truth) = scene();
        // Window 0: one agent and a padding row full of garbage; window 1: the scene.
        // Truth has 1 observed + 2 future frames: window 0's future is (1, 0), (2, 0).
        #[rustfmt::skip]
        let samples: Vec<f32> = [
            vec![1.0, 0.0, 2.0, 3.0,    999.0, 999.0, 999.0, 999.0], // window 0, sample 0
            vec![1.0, 1.0, 2.0, 1.0,    999.0, 999.0, 999.0, 999.0], // window 0, sample 1
            scene_samples,
        ]
        .concat();
        let mut truth = vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0, -999.0, -999.0, -999.0, -999.0, -999.0, -999.0];
        for agent in scene_truth.chunks_exact(4) {
            truth.extend_from_slice(&[-50.0, -50.0]);
            truth.extend_from_slice(agent);
        }
        let mask = [1.0, 0.0, 1.0, 1.0];
        let shape = ScoreShape { batch_size: 2, n_samples: 2, max_agents: 2, pred_len: 2, truth_frames: 3 };
        let mut acc = MetricAccumulator::new(2);
        acc.add_batch(&samples, &truth, &mask, &shape);
        // Window 0's agent: sample 0 (0, 3), sample 1 (1, 1): min ADE 1, min FDE 1.
        // Over 3 agents: ADE (1 + 0.5 + 1.5) / 3, FDE (1 + 0 + 0) / 3, joint ADE (1 + 4) / 3.
        // Horizon 1: window 0 min(0, 1) = 0, so ADE (0 + 0 + 2) / 3 and step-1 FDE (0 + 0 + 2) / 3.
        let third = 1.0 / 3.0;
        check(&acc.summary(), [1.0, third, 5.0 * third, third], (&[2.0 * third, 1.0], &[2.0 * third, third]), (3, 2));
        let mut difficult = MetricAccumulator::new(2);
        difficult.add_batch_selected(&samples, &truth, &mask, &shape, &[false, true]);
        check(&difficult.summary(), [1.0, 0.0, 2.0, 0.0], (&[1.0, 1.0], &[1.0, 0.0]), (2, 1));
    }

    #[test]
    fn it_agrees_with_the_joint_metric_for_one_sample() {
        let (samples, truth) = scene();
        let mut acc = MetricAccumulator::new(2);
        acc.add_scene(&samples[8..], &truth, 1, 2, 2);
        // Sample 1 only: A ADE 0.5 FDE 1, B ADE 4 FDE 6.
        check(&acc.summary(), [2.25, 3.5, 2.25, 3.5], (&[1.0, 2.25], &[1.0, 3.5]), (2, 1));
    }

    #[test]
    fn it_reports_nan_before_anything_is_scored() {
        let summary = MetricAccumulator::new(3).summary();
        assert!(summary.min_ade.is_nan() && summary.joint_min_fde.is_nan());
        assert_eq!(summary.min_ade_by_horizon.len(), 3);
    }

    #[test]
    #[should_panic(expected = "mask of window 0 must list real agents first")]
    fn it_refuses_a_mask_with_holes() {
        let shape = ScoreShape { batch_size: 1, n_samples: 1, max_agents: 2, pred_len: 1, truth_frames: 1 };
        MetricAccumulator::new(1).add_batch(&[0.0; 4], &[0.0; 4], &[0.0, 1.0], &shape);
    }
}
