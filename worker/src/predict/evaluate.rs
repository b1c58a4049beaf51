//! Evaluation of a trained predictor: minADE_K / minFDE_K overall and on the difficult subset, error vs horizon, ARI.
//! Implements the protocol of the paper's Section VI-B (Tables I-III) plus the hyperedge-vs-group score (ARI) on the synthetic crowds.
//!
//! Every window is predicted K times with hard (straight-through one-hot)
//! relation samples; the K samples differ through the sampled relations and, with
//! `output_sigma`, through positions drawn around the means (the scale picked on
//! validation windows by `predict.train`'s `eval.output_sigma_candidates`). The
//! per-agent minimum over samples is taken by [`MetricAccumulator`]. On data
//! with ground-truth groups, each window's argmax hyperedge membership of the
//! first relational step is scored against the groups at the last observed frame
//! with the adjusted Rand index, averaged over windows.

use std::collections::HashSet;
use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};

use super::data::{Batch, DifficultRule, WindowSet, batch_count};
use super::found_groups::{GroupSummary, GroupTally};
use super::loss::RelationStats;
use super::metrics::{MetricAccumulator, MetricSummary, ScoreShape};
use super::model::{Kernels, RelationalPredictor, RolloutInput};
use super::nn::Noise;

/// How to evaluate.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// K.
    pub samples: usize,
    /// Windows per batch.
    pub batch_size: usize,
    /// At most this many batches (0: all).
    pub max_batches: usize,
    /// The difficult subset's rule, when it should be scored.
    pub difficult: Option<DifficultRule>,
    /// Noise of the drawn positions ([`EvalConfig::output_sigma`](super::config::EvalConfig)).
    pub output_sigma: Option<f64>,
}

impl EvalOptions {
    /// The batches an evaluation of `n_windows` windows scores.
    pub fn batches(&self, n_windows: usize) -> usize {
        batch_count(n_windows, self.batch_size, self.max_batches)
    }
}

/// The scores of one evaluation.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// All windows.
    pub overall: MetricSummary,
    /// The difficult windows, when asked for and there are any.
    pub difficult: Option<MetricSummary>,
    /// The argmax memberships' groups against the true ones (mean ARI, groups found and
    /// true per window, the largest found group's share), when the set has groups and the
    /// model a group branch.
    pub groups: Option<GroupSummary>,
    /// Relation statistics averaged over batches.
    pub relations: RelationStats,
    /// Windows scored.
    pub n_windows: usize,
}

/// Tensors of one batch: observed `[b, n, obs, 2]`, future `[b, n, pred, 2]`, mask `[b, n]`.
pub fn batch_tensors(batch: &Batch, device: &Device) -> (Tensor<4>, Tensor<4>, Tensor<2>) {
    let (b, n, frames, obs) = (batch.batch_size, batch.max_agents, batch.n_frames, batch.obs_len);
    let all = Tensor::<4>::from_data(TensorData::new(batch.positions.clone(), [b, n, frames, 2]), device);
    let mask = Tensor::<2>::from_data(TensorData::new(batch.mask.clone(), [b, n]), device);
    (all.clone().narrow(2, 0, obs), all.narrow(2, obs, frames - obs), mask)
}

/// Scores `model` (in validation mode, on `device`) on `set`, calling `on_batch`
/// after each of its [`EvalOptions::batches`] batches (to report progress).
pub fn evaluate(
    model: &RelationalPredictor,
    set: &WindowSet,
    options: &EvalOptions,
    device: &Device,
    noise: &mut Noise,
    on_batch: &mut dyn FnMut(),
) -> Evaluation {
    let config = &model.config;
    let pred_len = set.protocol().pred_len;
    let difficult: Option<HashSet<usize>> =
        options.difficult.map(|rule| set.difficult_indices(&rule).into_iter().collect());
    let mut overall = MetricAccumulator::new(pred_len);
    let mut hard_subset = MetricAccumulator::new(pred_len);
    let mut groups = GroupTally::default();
    let mut stats = Vec::new();
    let mut batch = Batch::default();
    let indices: Vec<usize> = (0..set.len()).collect();
    let k = options.samples;
    // The host kernels, copied once for every batch (unused off burn-flex).
    let kernels = model.host_kernels().map_or(Kernels::Burn, |kernels| Kernels::Host(Arc::new(kernels)));
    for chunk in indices.chunks(options.batch_size.max(1)).take(options.batches(set.len())) {
        batch.fill(set, chunk);
        let (observed, _, mask) = batch_tensors(&batch, device);
        let input =
            RolloutInput { observed, mask: mask.clone(), output_sigma: options.output_sigma, kernels: kernels.clone() };
        let rollout = model.rollout(&input, config, k, true, noise);
        stats.push(RelationStats::of(&rollout, &mask));
        let [_, n, t, _] = rollout.means.dims();
        let b = batch.batch_size;
        let samples = rollout.means.reshape([k, b, n, t, 2]).swap_dims(0, 1); // [b, k, n, pred_len, 2]
        let samples: Vec<f32> = samples.into_data().try_to_vec::<f32>().expect("predictions are f32");
        let shape = ScoreShape { batch_size: b, n_samples: k, max_agents: n, pred_len, truth_frames: batch.n_frames };
        overall.add_batch(&samples, &batch.positions, &batch.mask, &shape);
        if let Some(difficult) = &difficult {
            let selected: Vec<bool> = batch.window_indices.iter().map(|index| difficult.contains(index)).collect();
            hard_subset.add_batch_selected(&samples, &batch.positions, &batch.mask, &shape, &selected);
        }
        if let (Some(membership), false) = (&rollout.membership, batch.groups.is_empty()) {
            let m = membership.dims()[2];
            let probs: Vec<f32> = membership.clone().into_data().try_to_vec::<f32>().expect("memberships are f32");
            let truth: Vec<Vec<i64>> = (0..b)
                .map(|w| {
                    let last_observed = |a: usize| batch.groups[(w * n + a) * batch.n_frames + batch.obs_len - 1];
                    (0..batch.n_agents[w]).map(last_observed).collect()
                })
                .collect();
            groups.add_batch(&probs, n, m, &truth);
        }
        on_batch();
    }
    let overall_summary = overall.summary();
    let difficult = difficult.and_then(|_| (0 < hard_subset.summary().n_agents).then(|| hard_subset.summary()));
    Evaluation {
        n_windows: overall_summary.n_scenes,
        overall: overall_summary,
        difficult,
        groups: groups.summary(),
        relations: mean_stats(&stats),
    }
}

fn mean_stats(stats: &[RelationStats]) -> RelationStats {
    let n = stats.len().max(1) as f64;
    let mean = |f: fn(&RelationStats) -> f64| stats.iter().map(f).sum::<f64>() / n;
    RelationStats {
        edge_no_relation: mean(|s| s.edge_no_relation),
        edge_entropy: mean(|s| s.edge_entropy),
        hyperedge_no_relation: mean(|s| s.hyperedge_no_relation),
        hyperedge_entropy: mean(|s| s.hyperedge_entropy),
        membership: mean(|s| s.membership),
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::data::{AgentCount, Part};
    use crate::predict::fixtures;

    #[test]
    fn the_difficult_subset_scores_exactly_the_windows_its_rule_selects() {
        let root = fixtures::dataset_root("evaluate-difficult");
        let set = fixtures::load(&root, Part::Test);
        let device = Device::flex();
        device.seed(2);
        let model = RelationalPredictor::new(&fixtures::model_config(Preset::Scg), &device);
        let agents: Vec<usize> = (0..set.len()).map(|i| set.window(i).n_agents()).collect();
        let fewest = *agents.iter().min().expect("windows");
        assert!(agents.iter().any(|&n| fewest < n), "the fixture needs windows of different sizes: {agents:?}");
        // Difficult: more agents than the smallest window has.
        let rule = DifficultRule { more_than: fewest, count: AgentCount::CompleteInWindow };
        let picked = set.difficult_indices(&rule);
        let options =
            EvalOptions { samples: 2, batch_size: 3, max_batches: 0, difficult: Some(rule), output_sigma: None };
        let scores =
            evaluate(&model, &set, &options, &device, &mut Noise::new(ChaCha8Rng::seed_from_u64(1)), &mut || {});
        let difficult = scores.difficult.expect("some windows are difficult");
        assert_eq!(difficult.n_scenes, picked.len());
        assert_eq!(difficult.n_agents, picked.iter().map(|&i| agents[i]).sum::<usize>());
        assert_eq!((scores.overall.n_scenes, scores.overall.n_agents), (set.len(), agents.iter().sum::<usize>()));
        assert!(difficult.min_ade.is_finite() && scores.overall.min_ade.is_finite());
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    /// Per agent: the smallest mean and the smallest final displacement over `k`
    /// sample-major rollouts (`means[s * b + w]`), averaged over the real agents.
    fn hand_min_ade_fde(means: &[f32], batch: &Batch, k: usize, pred_len: usize) -> (f64, f64) {
        let (b, n, frames, obs) = (batch.batch_size, batch.max_agents, batch.n_frames, batch.obs_len);
        let (mut ade_sum, mut fde_sum, mut agents) = (0.0, 0.0, 0usize);
        for w in 0..b {
            for a in (0..n).filter(|&a| batch.mask[w * n + a] == 1.0) {
                let distance = |s: usize, t: usize| {
                    let p = &means[(((s * b + w) * n + a) * pred_len + t) * 2..][..2];
                    let x = &batch.positions[((w * n + a) * frames + obs + t) * 2..][..2];
                    f64::from(p[0] - x[0]).hypot(f64::from(p[1] - x[1]))
                };
                let ade = |s: usize| (0..pred_len).map(|t| distance(s, t)).sum::<f64>() / pred_len as f64;
                ade_sum += (0..k).map(ade).fold(f64::INFINITY, f64::min);
                fde_sum += (0..k).map(|s| distance(s, pred_len - 1)).fold(f64::INFINITY, f64::min);
                agents += 1;
            }
        }
        (ade_sum / agents as f64, fde_sum / agents as f64)
    }

    #[test]
    fn min_ade_and_fde_are_per_agent_minima_over_the_samples_evaluate_drew() {
        let root = fixtures::dataset_root("evaluate-min-ade");
        let set = fixtures::load(&root, Part::Test);
        let device = Device::flex();
        device.seed(3);
        // The full model: its K samples differ through the sampled relations.
        let model = RelationalPredictor::new(&fixtures::model_config(Preset::Full), &device);
        let k = 4;
        let options =
            EvalOptions { samples: k, batch_size: set.len(), max_batches: 0, difficult: None, output_sigma: None };
        let scores =
            evaluate(&model, &set, &options, &device, &mut Noise::new(ChaCha8Rng::seed_from_u64(9)), &mut || {});

        // The same one batch, drawn again with the same noise, scored by hand.
        let mut batch = Batch::default();
        batch.fill(&set, &(0..set.len()).collect::<Vec<_>>());
        let (observed, _, mask) = batch_tensors(&batch, &device);
        let kernels = Kernels::Host(Arc::new(model.host_kernels().expect("flex kernels")));
        let input = RolloutInput { observed, mask, output_sigma: None, kernels };
        let rollout = model.rollout(&input, &model.config, k, true, &mut Noise::new(ChaCha8Rng::seed_from_u64(9)));
        let means: Vec<f32> = rollout.means.into_data().try_to_vec::<f32>().expect("f32");
        let pred_len = set.protocol().pred_len;
        let (ade, fde) = hand_min_ade_fde(&means, &batch, k, pred_len);
        let single = hand_min_ade_fde(&means, &batch, 1, pred_len);

        assert!((scores.overall.min_ade - ade).abs() < 1e-5, "{} vs {ade}", scores.overall.min_ade);
        assert!((scores.overall.min_fde - fde).abs() < 1e-5, "{} vs {fde}", scores.overall.min_fde);
        // More samples can only lower a minimum, and here they differ.
        assert!(ade < single.0 && fde <= single.1, "K = {k}: {ade} / {fde}; K = 1: {single:?}");
        std::fs::remove_dir_all(&root).expect("clean up");
    }
}
