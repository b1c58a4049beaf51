//! The training loss L = L_Rec + L_KL + L_SM + L_SH + L_SP (Section IV-E and IV-F).
//! Implements the Gaussian reconstruction NLL, the KL to the uniform prior and the three relation regularizers.
//!
//! Normalisation follows the NRI lineage (NOTES.md section 1): sums over edges,
//! hyperedges, steps and coordinates divided by the number of real agents in
//! the batch (NRI's N * batch). Over relational steps beta the relation terms
//! are averaged. The KL keeps its constant log L (NRI drops it), so the reported
//! value is a true KL >= 0; gradients are the same. Sparsity is the usable form
//! of KL(q || one-hot "no relation"): the cross-entropy -log q(no relation)
//! (NOTES.md section 1). Only edges between two real agents and hyperedges of
//! windows with agents count.

use burn::tensor::Tensor;

use super::config::ModelConfig;
use super::model::Rollout;

/// Guards the logarithms of probabilities.
const LOG_EPS: f64 = 1e-10;

/// The loss terms of one batch, each a scalar tensor (weights not applied).
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// L_Rec: sum over steps and coordinates of (x - mu)^2 / (2 sigma^2), per real agent.
    pub reconstruction: Tensor<1>,
    /// KL(q || uniform) of edges and hyperedges.
    pub kl: Tensor<1>,
    /// L_SM: KL(q_beta || q_beta+1) between consecutive relational steps.
    pub smoothness: Tensor<1>,
    /// L_SH: entropy of q.
    pub sharpness: Tensor<1>,
    /// L_SP: -log q(no relation).
    pub sparsity: Tensor<1>,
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
    let total = reconstruction.clone()
        + kl.clone().mul_scalar(config.kl_weight)
        + smoothness.clone().mul_scalar(config.smoothness_weight)
        + sharpness.clone().mul_scalar(config.sharpness_weight)
        + sparsity.clone().mul_scalar(config.sparsity_weight);
    LossTerms { reconstruction, kl, smoothness, sharpness, sparsity, total }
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
        self.mean_over_steps(|q| (q.clone() * q.clamp_min(LOG_EPS).log()).neg())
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
        let entropy4 = |q: Tensor<4>| (q.clone() * q.clamp_min(LOG_EPS).log()).neg();
        let entropy3 = |q: Tensor<3>| (q.clone() * q.clamp_min(LOG_EPS).log()).neg();
        let membership = rollout.membership.as_ref().map_or(f64::NAN, |m| {
            let [_, _, n_hyper] = m.dims();
            let real = mask.clone().sum().into_scalar::<f32>() as f64;
            (m.clone() * mask.clone().unsqueeze_dim::<3>(2)).sum().into_scalar::<f32>() as f64 / (real * n_hyper as f64)
        });
        Self {
            edge_no_relation: mean_edges(&|q| q.narrow(3, 0, 1)),
            edge_entropy: mean_edges(&|q| entropy4(q).sum_dim(3)),
            hyperedge_no_relation: mean_hyperedges(&|q| q.narrow(2, 0, 1)),
            hyperedge_entropy: mean_hyperedges(&|q| entropy3(q)),
            membership,
        }
    }
}
