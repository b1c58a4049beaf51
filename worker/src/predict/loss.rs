//! The training loss L = L_Rec + L_KL + L_SM + L_SH + L_SP (Section IV-E and IV-F).
//! Implements the Gaussian reconstruction NLL, the KL to the uniform prior and the three relation regularizers.
//!
//! L_Rec is sum (x - mu)^2 / (2 sigma^2): at the default sigma^2 = 1/2 exactly the
//! paper's sum ||x - mu||^2, so the paper's weights (KL 1, SM / SH / SP 0.001) keep the
//! paper's ratios to it; NRI's sigma^2 = 5e-5 stays available (`model.output_variance`).
//! Normalisation follows the NRI lineage (NOTES.md section 1): sums over edges,
//! hyperedges, steps and coordinates divided by the number of real agents in
//! the batch (NRI's N * batch). Over relational steps beta the relation terms
//! are averaged. The KL keeps its constant log L (NRI drops it), so the reported
//! value is a true KL >= 0; gradients are the same. Sparsity is the usable form
//! of KL(q || one-hot "no relation"): the cross-entropy -log q(no relation)
//! (NOTES.md section 1). Only edges between two real agents and hyperedges of
//! windows with agents count. An optional term beyond the paper, L_IM
//! (`model.membership_information_weight`, 0 by default), is minus the mutual
//! information between a window's real nodes and their hyperedges (Krause et al.'s
//! regularized information maximization): the mean entropy of each node's
//! membership row (I_PIM normalised over the M hyperedges) less the entropy of the
//! window's mean row, so every node is decisive and the hyperedges are all used.

use burn::tensor::Tensor;

use super::config::ModelConfig;
use super::model::Rollout;

/// Guards the logarithms of probabilities.
const LOG_EPS: f64 = 1e-10;

/// -q log q element by element: summed over a distribution's last axis, its entropy.
fn neg_q_log_q<const D: usize>(q: Tensor<D>) -> Tensor<D> {
    (q.clone() * q.clamp_min(LOG_EPS).log()).neg()
}

/// The loss terms of one batch, each a scalar tensor (weights not applied).
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// L_Rec: sum over steps and coordinates of (x - mu)^2 / (2 sigma^2), per real agent
    /// (sigma^2 = 1/2 by default: the paper's squared error).
    pub reconstruction: Tensor<1>,
    /// KL(q || uniform) of edges and hyperedges.
    pub kl: Tensor<1>,
    /// L_SM: KL(q_beta || q_beta+1) between consecutive relational steps.
    pub smoothness: Tensor<1>,
    /// L_SH: entropy of q.
    pub sharpness: Tensor<1>,
    /// L_SP: -log q(no relation).
    pub sparsity: Tensor<1>,
    /// L_IM: minus the node-hyperedge mutual information of the memberships, per
    /// real agent (zero without a group branch).
    pub membership_information: Tensor<1>,
    /// The weighted total.
    pub total: Tensor<1>,
}

/// The loss of `rollout` (one sample per window) against the true future.
///
/// # Shapes
/// - `future`: `[batch, n, pred_len, 2]`
/// - `mask`: `[batch, n]`
pub fn loss(rollout: &Rollout, future: Tensor<4>, mask: Tensor<2>, config: &ModelConfig) -> LossTerms {
    let n_agents = mask.clone().sum().clamp_min(1.0); // [1]
    // L_Rec as a Gaussian NLL with constant variance (constant terms dropped).
    let squared = (rollout.means.clone() - future).powi_scalar(2) * mask.clone().unsqueeze_dims::<4>(&[2, 3]);
    let reconstruction = squared.sum().div_scalar(2.0 * config.output_variance) / n_agents.clone();

    let edge_weight = rollout.edge_mask.clone().unsqueeze_dim::<4>(3); // [batch, n, n, 1]
    // A window's hyperedges count when it has real agents.
    let window_weight = mask.clone().max_dim(1).unsqueeze_dim::<3>(2); // [batch, 1, 1]
    let zero = n_agents.clone().mul_scalar(0.0); // [1]
    let edges = RelationSet { probs: &rollout.edge_probs, weigh: |t| t * edge_weight.clone(), zero: zero.clone() };
    let hyperedges = RelationSet { probs: &rollout.hyperedge_probs, weigh: |t| t * window_weight.clone(), zero };

    let per_agent = |t: Tensor<1>| t / n_agents.clone();
    let kl = per_agent(edges.kl_uniform() + hyperedges.kl_uniform());
    let smoothness = per_agent(edges.smoothness() + hyperedges.smoothness());
    let sharpness = per_agent(edges.entropy() + hyperedges.entropy());
    let sparsity = per_agent(edges.sparsity() + hyperedges.sparsity());
    let membership_information = match &rollout.membership {
        Some(probs) => per_agent(membership_information(probs.clone(), mask)),
        None => n_agents.clone().mul_scalar(0.0),
    };
    let total = reconstruction.clone()
        + kl.clone().mul_scalar(config.kl_weight)
        + smoothness.clone().mul_scalar(config.smoothness_weight)
        + sharpness.clone().mul_scalar(config.sharpness_weight)
        + sparsity.clone().mul_scalar(config.sparsity_weight)
        + membership_information.clone().mul_scalar(config.membership_information_weight);
    LossTerms { reconstruction, kl, smoothness, sharpness, sparsity, membership_information, total }
}

/// Sum over windows of sum_i H(q_i) - n_w H(mean_i q_i), q_i node i's memberships
/// normalised over the hyperedges, over the window's n_w real nodes.
///
/// # Shapes
/// - `probs`: `[batch, n, M]` (I_PIM); `mask`: `[batch, n]`
fn membership_information(probs: Tensor<3>, mask: Tensor<2>) -> Tensor<1> {
    let entropy = |q: Tensor<3>| neg_q_log_q(q).sum_dim(2); // [.., .., 1]
    let real = mask.unsqueeze_dim::<3>(2); // [batch, n, 1]
    let rows = probs.clone() / probs.sum_dim(2).clamp_min(LOG_EPS); // [batch, n, M]
    let nodes = (entropy(rows.clone()) * real.clone()).sum(); // [1]
    let count = real.clone().sum_dim(1); // [batch, 1, 1]
    let mean = (rows * real).sum_dim(1) / count.clone().clamp_min(1.0); // [batch, 1, M]
    let windows = (entropy(mean) * count).sum(); // [1]
    nodes - windows
}

/// Masked sums over the relations of each step, averaged over steps.
struct RelationSet<'a, const D: usize, F: Fn(Tensor<D>) -> Tensor<D>> {
    probs: &'a [Tensor<D>],
    weigh: F,
    zero: Tensor<1>,
}

impl<const D: usize, F: Fn(Tensor<D>) -> Tensor<D>> RelationSet<'_, D, F> {
    fn zero(&self) -> Tensor<1> {
        self.zero.clone()
    }

    /// Mean over steps of `term(q_beta)` summed under the weights.
    fn mean_over_steps(&self, term: impl Fn(Tensor<D>) -> Tensor<D>) -> Tensor<1> {
        let n = self.probs.len();
        self.probs
            .iter()
            .fold(self.zero(), |acc, p| acc + (self.weigh)(term(p.clone())).sum())
            .div_scalar(n.max(1) as f64)
    }

    /// sum q log(q L) (KL to the uniform prior over L types).
    fn kl_uniform(&self) -> Tensor<1> {
        self.mean_over_steps(|q| {
            let types = q.dims()[D - 1] as f64;
            q.clone() * q.clamp_min(LOG_EPS).log().add_scalar(types.ln())
        })
    }

    /// sum -q log q.
    fn entropy(&self) -> Tensor<1> {
        self.mean_over_steps(neg_q_log_q)
    }

    /// sum -log q(type 0).
    fn sparsity(&self) -> Tensor<1> {
        self.mean_over_steps(|q| q.narrow(D - 1, 0, 1).clamp_min(LOG_EPS).log().neg())
    }

    /// Mean over consecutive steps of sum KL(q_beta || q_beta+1); zero for one step.
    fn smoothness(&self) -> Tensor<1> {
        let pairs = self.probs.len().saturating_sub(1);
        let mut acc = self.zero();
        for window in self.probs.windows(2) {
            let (p, q) = (window[0].clone(), window[1].clone());
            let kl = p.clone() * (p.clamp_min(LOG_EPS).log() - q.clamp_min(LOG_EPS).log());
            acc = acc + (self.weigh)(kl).sum();
        }
        acc.div_scalar(pairs.max(1) as f64)
    }
}

/// Sparsity and entropy of inferred relations, for monitoring.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RelationStats {
    /// Mean q("no edge") over real edges and steps.
    pub edge_no_relation: f64,
    /// Mean entropy of q over real edges and steps (nats).
    pub edge_entropy: f64,
    /// Mean q("no hyperedge") over hyperedges and steps.
    pub hyperedge_no_relation: f64,
    /// Mean entropy of the hyperedge-type distributions (nats).
    pub hyperedge_entropy: f64,
    /// Mean membership probability I_PIM over real agents and hyperedges.
    pub membership: f64,
}

impl RelationStats {
    /// The statistics of one rollout; absent branches give NaN.
    pub fn of(rollout: &Rollout, mask: &Tensor<2>) -> Self {
        let edge_weight = rollout.edge_mask.clone().unsqueeze_dim::<4>(3);
        let n_edges = rollout.edge_mask.clone().sum().into_scalar::<f32>() as f64;
        let mean_edges = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| -> f64 {
            let steps = rollout.edge_probs.len() as f64;
            let sum: f64 = rollout
                .edge_probs
                .iter()
                .map(|q| (f(q.clone()) * edge_weight.clone()).sum().into_scalar::<f32>() as f64)
                .sum();
            sum / (steps * n_edges)
        };
        let mean_hyperedges = |f: &dyn Fn(Tensor<3>) -> Tensor<3>| -> f64 {
            let count = rollout.hyperedge_probs.len() as f64;
            let sum: f64 = rollout
                .hyperedge_probs
                .iter()
                .map(|q| f(q.clone()).sum_dim(2).mean().into_scalar::<f32>() as f64)
                .sum();
            sum / count
        };
        let membership = rollout.membership.as_ref().map_or(f64::NAN, |m| {
            let [_, _, n_hyper] = m.dims();
            let real = mask.clone().sum().into_scalar::<f32>() as f64;
            (m.clone() * mask.clone().unsqueeze_dim::<3>(2)).sum().into_scalar::<f32>() as f64 / (real * n_hyper as f64)
        });
        Self {
            edge_no_relation: mean_edges(&|q| q.narrow(3, 0, 1)),
            edge_entropy: mean_edges(&|q| neg_q_log_q(q).sum_dim(3)),
            hyperedge_no_relation: mean_hyperedges(&|q| q.narrow(2, 0, 1)),
            hyperedge_entropy: mean_hyperedges(&|q| neg_q_log_q(q)),
            membership,
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::fixtures;

    /// q of edge (i, j) at two relational steps over two types: the real edges are
    /// (0, 1) and (1, 0); agent 2 is padding, and every edge touching it (and the
    /// diagonal) holds a distribution the loss must ignore.
    const EDGES: [[[f64; 2]; 2]; 2] = [[[0.8, 0.2], [0.5, 0.5]], [[0.6, 0.4], [0.5, 0.5]]];
    /// q of hyperedge m at two steps over two types.
    const HYPEREDGES: [[[f64; 2]; 2]; 2] = [[[0.9, 0.1], [0.3, 0.7]], [[0.7, 0.3], [0.3, 0.7]]];
    const IGNORED: [f64; 2] = [0.1, 0.9];

    /// The batch of one window: means, future, mask and the rollout.
    fn scene(padded_error: f32, ignored: [f64; 2]) -> (Rollout, Tensor<4>, Tensor<2>) {
        let device = Device::flex();
        let (n, steps) = (3, 2);
        let mut means = vec![0.0f32; n * 2 * 2];
        means[8..].iter_mut().for_each(|v| *v = padded_error); // agent 2's prediction is off by anything
        // Agent 0 misses by (1, 0) then (0, 2), agent 1 by (3, 0) then (0, 0).
        let future = vec![1.0f32, 0.0, 0.0, 2.0, 3.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0, 5.0];
        let edge_probs = (0..steps)
            .map(|step| {
                let mut q = Vec::new();
                for i in 0..n {
                    for j in 0..n {
                        let p = match (i, j) {
                            (0, 1) => EDGES[step][0],
                            (1, 0) => EDGES[step][1],
                            _ => ignored,
                        };
                        q.extend(p.map(|v| v as f32));
                    }
                }
                Tensor::<4>::from_data(TensorData::new(q, [1, n, n, 2]), &device)
            })
            .collect();
        let hyperedge_probs = (0..steps)
            .map(|step| {
                let q: Vec<f32> = HYPEREDGES[step].iter().flatten().map(|&v| v as f32).collect();
                Tensor::<3>::from_data(TensorData::new(q, [1, 2, 2]), &device)
            })
            .collect();
        let mut edge_mask = vec![0.0f32; n * n];
        edge_mask[1] = 1.0; // (0, 1)
        edge_mask[n] = 1.0; // (1, 0)
        let rollout = Rollout {
            means: Tensor::from_data(TensorData::new(means, [1, n, 2, 2]), &device),
            edge_probs,
            hyperedge_probs,
            membership: None,
            incidences: Vec::new(),
            edge_mask: Tensor::from_data(TensorData::new(edge_mask, [1, n, n]), &device),
        };
        let future = Tensor::from_data(TensorData::new(future, [1, n, 2, 2]), &device);
        let mask = Tensor::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0], [1, n]), &device);
        (rollout, future, mask)
    }

    fn config() -> ModelConfig {
        let mut config = fixtures::model_config(Preset::Full);
        (config.kl_weight, config.smoothness_weight, config.sharpness_weight, config.sparsity_weight) =
            (1.0, 0.1, 0.01, 0.001);
        config.output_variance = 0.5;
        config
    }

    fn scalar(t: &Tensor<1>) -> f64 {
        f64::from(t.clone().into_scalar::<f32>())
    }

    /// Sum over both steps' relations of `term`, averaged over steps.
    fn by_hand(term: impl Fn(&[f64; 2]) -> f64) -> f64 {
        let edges: f64 = EDGES.iter().flatten().map(&term).sum();
        let hyperedges: f64 = HYPEREDGES.iter().flatten().map(&term).sum();
        (edges + hyperedges) / 2.0
    }

    fn close(got: f64, want: f64, what: &str) {
        assert!((got - want).abs() < 1e-5 * (1.0 + want.abs()), "{what}: {got}, by hand {want}");
    }

    #[test]
    fn every_term_has_its_hand_computed_value_per_real_agent() {
        let (rollout, future, mask) = scene(0.0, IGNORED);
        let terms = loss(&rollout, future, mask, &config());
        let agents = 2.0;
        // The paper's L_Rec: squared misses 1 + 4 + 9, agent 2 left out.
        close(scalar(&terms.reconstruction), 14.0 / agents, "L_Rec");
        let ln = |v: f64| v.ln();
        close(scalar(&terms.kl), by_hand(|q| q.iter().map(|&p| p * ln(2.0 * p)).sum()) / agents, "KL to uniform");
        close(scalar(&terms.sharpness), by_hand(|q| q.iter().map(|&p| -p * ln(p)).sum()) / agents, "L_SH");
        close(scalar(&terms.sparsity), by_hand(|q| -ln(q[0])) / agents, "L_SP");
        // L_SM: KL(q_1 || q_2) of each relation, one pair of steps.
        let kl = |p: &[f64; 2], q: &[f64; 2]| p.iter().zip(q).map(|(&a, &b)| a * ln(a / b)).sum::<f64>();
        let smooth = kl(&EDGES[0][0], &EDGES[1][0])
            + kl(&EDGES[0][1], &EDGES[1][1])
            + kl(&HYPEREDGES[0][0], &HYPEREDGES[1][0])
            + kl(&HYPEREDGES[0][1], &HYPEREDGES[1][1]);
        close(scalar(&terms.smoothness), smooth / agents, "L_SM");
        let weighted = scalar(&terms.reconstruction)
            + scalar(&terms.kl)
            + 0.1 * scalar(&terms.smoothness)
            + 0.01 * scalar(&terms.sharpness)
            + 0.001 * scalar(&terms.sparsity);
        close(scalar(&terms.total), weighted, "the weighted total");
    }

    #[test]
    fn regularizers_point_the_way_their_names_say() {
        let (rollout, future, mask) = scene(0.0, IGNORED);
        let terms = loss(&rollout, future, mask, &config());
        // Every term is a divergence, an entropy or a negative log-probability: >= 0.
        for (name, term) in
            [("KL", &terms.kl), ("SM", &terms.smoothness), ("SH", &terms.sharpness), ("SP", &terms.sparsity)]
        {
            assert!(scalar(term) >= 0.0, "{name} is negative: {}", scalar(term));
        }
        // Identical consecutive steps are perfectly smooth; sharper and sparser relations
        // lower SH and SP.
        let device = Device::flex();
        let constant = |q: [f32; 2]| Tensor::<4>::from_data(TensorData::new([q; 9].concat(), [1, 3, 3, 2]), &device);
        let with = |q: [f32; 2]| Rollout {
            edge_probs: vec![constant(q), constant(q)],
            hyperedge_probs: Vec::new(),
            ..rollout.clone()
        };
        let (_, future, mask) = scene(0.0, IGNORED);
        let of = |q: [f32; 2]| loss(&with(q), future.clone(), mask.clone(), &config());
        let (soft, sharp, none) = (of([0.5, 0.5]), of([0.05, 0.95]), of([0.95, 0.05]));
        assert_eq!(scalar(&soft.smoothness), 0.0);
        assert!(scalar(&sharp.sharpness) < scalar(&soft.sharpness), "a sharper q has less entropy");
        assert!(scalar(&none.sparsity) < scalar(&sharp.sparsity), "more 'no relation' costs less sparsity");
        assert!(scalar(&soft.kl).abs() < 1e-6, "a uniform q is the prior");
    }

    #[test]
    fn padded_agents_and_their_edges_change_nothing() {
        let config = config();
        let (rollout, future, mask) = scene(0.0, IGNORED);
        let base = loss(&rollout, future, mask, &config);
        let (rollout, future, mask) = scene(40.0, [0.999, 0.001]);
        let moved = loss(&rollout, future, mask, &config);
        for (name, a, b) in [
            ("L_Rec", &base.reconstruction, &moved.reconstruction),
            ("KL", &base.kl, &moved.kl),
            ("SM", &base.smoothness, &moved.smoothness),
            ("SH", &base.sharpness, &moved.sharpness),
            ("SP", &base.sparsity, &moved.sparsity),
        ] {
            assert_eq!(scalar(a), scalar(b), "{name} saw a padded agent");
        }
    }

    #[test]
    fn membership_information_is_node_entropy_less_window_entropy() {
        let device = Device::flex();
        let (rollout, future, mask) = scene(0.0, IGNORED);
        // Agents 0 and 1 are real (rows normalised to (0.75, 0.25) and (0.2, 0.8));
        // agent 2's row is padding and must not count.
        let probs = [[0.9f32, 0.3], [0.2, 0.8], [0.5, 0.5]];
        let membership = Tensor::<3>::from_data(TensorData::new(probs.concat(), [1, 3, 2]), &device);
        let rollout = Rollout { membership: Some(membership), ..rollout };
        let mut config = config();
        config.membership_information_weight = 0.5;
        let h = |q: &[f64]| q.iter().map(|&p| -p * p.ln()).sum::<f64>();
        let (q0, q1) = ([0.75, 0.25], [0.2, 0.8]);
        let mean = [(q0[0] + q1[0]) / 2.0, (q0[1] + q1[1]) / 2.0];
        let want = (h(&q0) + h(&q1) - 2.0 * h(&mean)) / 2.0;
        let terms = loss(&rollout, future.clone(), mask.clone(), &config);
        close(scalar(&terms.membership_information), want, "L_IM");
        let off = ModelConfig { membership_information_weight: 0.0, ..config.clone() };
        let without = loss(&rollout, future.clone(), mask.clone(), &off);
        close(scalar(&terms.total) - scalar(&without.total), 0.5 * want, "its weight in the total");
        // Its lowest value: decisive nodes spread evenly over the hyperedges (-ln 2 per
        // agent); everyone in the same hyperedge scores 0, as does indecision.
        let of = |rows: [[f32; 2]; 3]| {
            let membership = Tensor::<3>::from_data(TensorData::new(rows.concat(), [1, 3, 2]), &device);
            let rollout = Rollout { membership: Some(membership), ..rollout.clone() };
            scalar(&loss(&rollout, future.clone(), mask.clone(), &config).membership_information)
        };
        close(of([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]), -(2.0f64).ln(), "split");
        close(of([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), 0.0, "together");
        close(of([[0.5, 0.5], [0.5, 0.5], [1.0, 0.0]]), 0.0, "undecided");
    }

    #[test]
    fn the_reconstruction_weight_is_the_papers_by_default() {
        // sigma^2 = 1/2: L_Rec is the plain squared error, so an NRI-scale sigma^2 (5e-5)
        // would weigh it 10^4 times more against the same regularizers.
        let config =
            crate::predict::config::ModelSection::default().resolve(crate::predict::data::DatasetName::EthUcy, 8, 12);
        assert_eq!(config.output_variance, 0.5);
        let (rollout, future, mask) = scene(0.0, IGNORED);
        let paper = loss(&rollout, future.clone(), mask.clone(), &config);
        let nri = loss(&rollout, future, mask, &ModelConfig { output_variance: 5e-5, ..config });
        close(scalar(&paper.reconstruction), 7.0, "L_Rec at the default");
        close(scalar(&nri.reconstruction) / scalar(&paper.reconstruction), 1e4, "NRI's scale");
    }
}
