//! The encoder: relational reasoning over a window of states (Section IV-B).
//! Implements f_h, eq. graph_attention, the second-round edge update, f_PIM / f_im and eq. hypergraph_attention.
//!
//! It is split where the Gumbel sample enters: [`Encoder::pairwise`] is
//! deterministic in the window (history embedding, attention, both edge rounds,
//! the membership logits), so at evaluation it runs once per window and its
//! outputs are repeated for the K samples; [`Encoder::group`] runs after the
//! incidence matrix has been sampled. Padded agents (mask 0) neither send nor
//! receive messages and belong to no hyperedge.
//!
//! Pair tensors are indexed `[batch, i, j]`: the directed edge from j to i.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::leaky_relu;
use burn::tensor::{Device, Tensor};

use super::config::{Attention, ModelConfig};
use super::nn::{Mlp, PairMlp, Pairs, weighted_softmax};

/// Negative slope of the GAT LeakyReLU (GAT's value; the paper gives none).
pub(crate) const LEAKY_SLOPE: f64 = 0.2;
/// Guards divisions by attention sums and member counts.
pub(crate) const EPS: f64 = 1e-10;

/// The encoder's modules. Should be created with [`Encoder::new`].
#[derive(Module, Debug)]
pub struct Encoder {
    /// f_h: history embedding of a window's positions and velocities.
    pub history: Mlp,
    /// W of eq. graph_attention.
    pub attention_w: Linear,
    /// a^T of eq. graph_attention, split into the receiver half and the sender half.
    pub attention_a: Linear,
    /// f^1_CG,e: first-round edge update on the attention-scaled pair.
    pub edge1: PairMlp,
    /// f^1_CG,v: first-round node update, giving v^social.
    pub node1: Mlp,
    /// f^2_CG,e: second-round edge update on [v^1_i, v^1_j], giving L_CG logits.
    pub edge2: PairMlp,
    /// f_PIM: membership logits of each node for the M hyperedges.
    pub incidence: Mlp,
    /// f^1_HG,e: hyperedge update on the weighted member sum.
    pub hyper_edge1: Mlp,
    /// W_1 of eq. hypergraph_attention (on hyperedges).
    pub hyper_w1: Linear,
    /// W_2 of eq. hypergraph_attention (on nodes).
    pub hyper_w2: Linear,
    /// a^T of eq. hypergraph_attention, split into the hyperedge half and the node half.
    pub hyper_a: Linear,
    /// f^1_HG,v: node update from the hyperedges it belongs to.
    pub hyper_node1: Mlp,
    /// f^2_HG,e: hyperedge update on the member sum, giving L_HG logits.
    pub hyper_edge2: Mlp,
    /// Attention weights: learned or equal.
    #[module(skip)]
    pub attention: Attention,
}

/// What [`Encoder::pairwise`] computes for one window.
#[derive(Debug, Clone)]
pub struct PairwiseCode {
    /// v^self = f_h(window), `[batch, n, hidden]`.
    pub v_self: Tensor<3>,
    /// v^1_CG = [v^self, v^social], `[batch, n, 2 hidden]`.
    pub v1: Tensor<3>,
    /// alpha_ij, rows summing to 1 over real neighbours, `[batch, n, n]`.
    pub alpha: Tensor<3>,
    /// e^2_CG edge-type logits, `[batch, n, n, edge_types]` (0 where `edge_mask` is 0).
    pub edge_logits: Tensor<4>,
    /// f_PIM membership logits, `[batch, n, M]`.
    pub membership_logits: Tensor<3>,
    /// 1 for real agents, `[batch, n]`.
    pub node_mask: Tensor<2>,
    /// 1 for edges between two different real agents, `[batch, n, n]`.
    pub edge_mask: Tensor<3>,
}

impl PairwiseCode {
    /// The same code repeated `k` times along the batch axis (sample-major: row
    /// `s * batch + b` is sample s of window b).
    #[must_use]
    pub fn repeat(&self, k: usize) -> Self {
        match k {
            1 => self.clone(),
            _ => Self {
                v_self: self.v_self.clone().repeat_dim(0, k),
                v1: self.v1.clone().repeat_dim(0, k),
                alpha: self.alpha.clone().repeat_dim(0, k),
                edge_logits: self.edge_logits.clone().repeat_dim(0, k),
                membership_logits: self.membership_logits.clone().repeat_dim(0, k),
                node_mask: self.node_mask.clone().repeat_dim(0, k),
                edge_mask: self.edge_mask.clone().repeat_dim(0, k),
            },
        }
    }
}

impl Encoder {
    /// The encoder of `config` reading windows of `config.encoding_horizon` frames.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let h = config.hidden;
        let d_window = config.encoding_horizon * 4;
        Self {
            history: Mlp::new(d_window, h, h, 3, device),
            attention_w: LinearConfig::new(h, h).with_bias(false).init(device),
            attention_a: LinearConfig::new(h, 2).with_bias(false).init(device),
            edge1: PairMlp::new(h, h, h, 3, device),
            node1: Mlp::new(h, h, h, 3, device),
            edge2: PairMlp::new(2 * h, h, config.edge_types, 3, device),
            incidence: Mlp::new(2 * h, h, config.max_hyperedges, 3, device),
            hyper_edge1: Mlp::new(2 * h, h, h, 3, device),
            hyper_w1: LinearConfig::new(h, h).with_bias(false).init(device),
            hyper_w2: LinearConfig::new(2 * h, h).with_bias(false).init(device),
            hyper_a: LinearConfig::new(h, 2).with_bias(false).init(device),
            hyper_node1: Mlp::new(h, h, h, 3, device),
            hyper_edge2: Mlp::new(h, h, config.hyperedge_types, 3, device),
            attention: config.attention,
        }
    }

    /// f_h, eq. graph_attention and the second edge round on one window.
    ///
    /// # Shapes
    /// - `window`: `[batch, n, horizon, 2]` positions (normalised frame)
    /// - `node_mask`: `[batch, n]`
    ///
    /// # Panics
    /// If the window's horizon differs from the configured encoding horizon.
    pub fn pairwise(&self, window: Tensor<4>, node_mask: Tensor<2>) -> PairwiseCode {
        let [batch, n, horizon, _] = window.dims();
        let d_window = self.history.layers[0].weight.dims()[0];
        assert_eq!(horizon * 4, d_window, "window of {horizon} frames for an encoder of {} frames", d_window / 4);
        let device = window.device();

        // Inputs of f_h: positions and velocities (the first velocity is zero).
        let velocity = window.clone().narrow(2, 1, horizon - 1) - window.clone().narrow(2, 0, horizon - 1);
        let velocity = Tensor::cat(vec![Tensor::zeros([batch, n, 1, 2], &device), velocity], 2); // [batch, n, horizon, 2]
        let features = Tensor::cat(vec![window, velocity], 3).reshape([batch, n, horizon * 4]); // [batch, n, 4 horizon]
        let v_self = self.history.forward(features) * node_mask.clone().unsqueeze_dim::<3>(2); // [batch, n, h]

        // Edge mask: both ends real, no self-loops.
        let eye = Tensor::<2>::eye(n, &device).unsqueeze::<3>(); // [1, n, n]
        let edge_mask = node_mask.clone().unsqueeze_dim::<3>(2) * node_mask.clone().unsqueeze_dim::<3>(1); // [batch, n, n]
        let edge_mask = edge_mask * eye.neg().add_scalar(1.0); // [batch, n, n]

        // eq. graph_attention: alpha_ij = softmax_j LeakyReLU(a^T [W v_i, W v_j]) over real neighbours.
        let alpha = if self.attention.graph_learned() {
            let scores = self.attention_a.forward(self.attention_w.forward(v_self.clone())); // [batch, n, 2]
            let receiver = scores.clone().narrow(2, 0, 1); // [batch, n, 1]
            let sender = scores.narrow(2, 1, 1).swap_dims(1, 2); // [batch, 1, n]
            weighted_softmax(leaky_relu(receiver + sender, LEAKY_SLOPE), edge_mask.clone()) // [batch, n, n]
        } else {
            edge_mask.clone() / edge_mask.clone().sum_dim(2).add_scalar(EPS) // [batch, n, n]
        };
        // e^1_ij = f^1_CG,e([alpha_ij / (alpha_ij + alpha_ji) v_i, alpha_ji / (alpha_ij + alpha_ji) v_j]).
        let pair_sum = (alpha.clone() + alpha.clone().swap_dims(1, 2)).add_scalar(EPS); // [batch, n, n]
        let share = alpha.clone() / pair_sum; // [batch, n, n]
        // The pair MLPs run on the real pairs only (alpha is 0 elsewhere, edge logits are
        // masked downstream): P = sum_b n_b (n_b - 1) rows instead of batch n^2.
        let pairs = Pairs::of(&edge_mask);
        let (left, right) = (pairs.at(share.clone(), false), pairs.at(share, true)); // [P]
        // v^social_i = f^1_CG,v(sum_j alpha_ij e^1_ij).
        let weights = pairs.at(alpha.clone(), false); // [P]
        let aggregated =
            self.edge1.weighted_sum_at(v_self.clone(), v_self.clone(), &pairs, (Some(left), Some(right)), weights); // [batch, n, h]
        let v_social = self.node1.forward(aggregated); // [batch, n, h]
        // v^1_CG = [v^self, v^social]; e^2_CG = f^2_CG,e([v^1_i, v^1_j]).
        let v1 = Tensor::cat(vec![v_self.clone(), v_social], 2) * node_mask.clone().unsqueeze_dim::<3>(2); // [batch, n, 2h]
        let edge_logits = pairs.scatter(self.edge2.forward_at(v1.clone(), v1.clone(), &pairs, None, None)); // [batch, n, n, L_CG]
        // I_PIM = f_PIM(V^1_CG).
        let membership_logits = self.incidence.forward(v1.clone()); // [batch, n, M]
        PairwiseCode { v_self, v1, alpha, edge_logits, membership_logits, node_mask, edge_mask }
    }

    /// eq. hypergraph_attention given a sampled (soft or hard) incidence matrix;
    /// returns the hyperedge-type logits e^2_HG.
    ///
    /// # Shapes
    /// - `incidence`: `[batch, n, M]`, zero on padded agents
    /// - output: `[batch, M, hyperedge_types]`
    pub fn group(&self, code: &PairwiseCode, incidence: Tensor<3>) -> Tensor<3> {
        let members_t = incidence.clone().swap_dims(1, 2); // [batch, M, n]
        // alpha_im = (1 / (N_Hm - 1)) sum_{j in H_m, j != i} alpha_ij; alpha has a zero diagonal.
        let count = incidence.clone().sum_dim(1); // [batch, 1, M]
        let others = (count - incidence.clone()).clamp_min(1e-6); // [batch, n, M]
        let alpha_im = code.alpha.clone().matmul(incidence.clone()) / others; // [batch, n, M]
        // e^1_HG,m = f^1_HG,e(sum_{i in H_m} alpha_im / (sum_{n: i in H_n} alpha_in) v^1_i).
        let weighted = incidence.clone() * alpha_im; // [batch, n, M]
        let share = weighted.clone() / weighted.sum_dim(2).add_scalar(EPS); // [batch, n, M]
        let e1 = self.hyper_edge1.forward(share.swap_dims(1, 2).matmul(code.v1.clone())); // [batch, M, h]
        // alpha_mi = softmax over members i of LeakyReLU(a^T [W_1 e^1_m, W_2 v^1_i]).
        let alpha_mi = if self.attention.hypergraph_learned() {
            let edge_side = self.hyper_a.forward(self.hyper_w1.forward(e1.clone())).narrow(2, 0, 1); // [batch, M, 1]
            let node_side = self.hyper_a.forward(self.hyper_w2.forward(code.v1.clone())).narrow(2, 1, 1); // [batch, n, 1]
            let scores = leaky_relu(edge_side + node_side.swap_dims(1, 2), LEAKY_SLOPE); // [batch, M, n]
            weighted_softmax(scores, members_t.clone()) // [batch, M, n]
        } else {
            members_t.clone() / members_t.clone().sum_dim(2).add_scalar(EPS) // [batch, M, n]
        };
        // v^1_HG,i = f^1_HG,v(sum_{m: i in H_m} alpha_mi e^1_m); alpha_mi is zero outside H_m.
        let v1_hg = self.hyper_node1.forward(alpha_mi.swap_dims(1, 2).matmul(e1)); // [batch, n, h]
        let v1_hg = v1_hg * code.node_mask.clone().unsqueeze_dim::<3>(2); // [batch, n, h]
        // e^2_HG,m = f^2_HG,e(sum_{i in H_m} v^1_HG,i).
        self.hyper_edge2.forward(members_t.matmul(v1_hg)) // [batch, M, L_HG]
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Distribution, TensorData};

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::fixtures;

    /// f(I) = sum(group(code, I) * R): a scalar through eq. hypergraph_attention.
    fn objective(encoder: &Encoder, code: &PairwiseCode, incidence: Tensor<3>, weights: &Tensor<3>) -> Tensor<1> {
        (encoder.group(code, incidence) * weights.clone()).sum()
    }

    #[test]
    fn hypergraph_attention_gradients_match_finite_differences() {
        let device = Device::flex().autodiff();
        device.seed(11);
        let mut config = fixtures::model_config(Preset::Full);
        config.hidden = 6;
        let encoder = Encoder::new(&config, &device);
        let (b, n, m) = (1, 4, config.max_hyperedges);
        let window = Tensor::<4>::random([b, n, config.encoding_horizon, 2], Distribution::Default, &device);
        let mask = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 1.0, 1.0, 0.0], [b, n]), &device);
        let code = encoder.pairwise(window, mask.clone());
        let weights = Tensor::<3>::random([b, m, config.hyperedge_types], Distribution::Normal(0.0, 1.0), &device);
        let base: Vec<f32> = Tensor::<3>::random([b, n, m], Distribution::Uniform(0.2, 0.8), &device)
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        // Padded agent 3 is no member of anything.
        let base: Vec<f32> = base.iter().enumerate().map(|(i, &v)| if i / m == 3 { 0.0 } else { v }).collect();
        let leaf = Tensor::<3>::from_data(TensorData::new(base.clone(), [b, n, m]), &device).require_grad();
        let grads = objective(&encoder, &code, leaf.clone(), &weights).backward();
        let analytic: Vec<f32> = leaf.grad(&grads).expect("gradient").into_data().try_to_vec::<f32>().expect("f32");
        let inner = device.clone().inner();
        let (encoder_plain, code_plain, weights_plain) = (encoder.valid(), code_without_grad(&code), weights.inner());
        let at = |values: Vec<f32>| -> f64 {
            let incidence = Tensor::<3>::from_data(TensorData::new(values, [b, n, m]), &inner);
            f64::from(objective(&encoder_plain, &code_plain, incidence, &weights_plain).into_scalar::<f32>())
        };
        let h = 1e-2f32;
        let mut checked = 0;
        for index in 0..(3 * m) {
            let (mut plus, mut minus) = (base.clone(), base.clone());
            plus[index] += h;
            minus[index] -= h;
            let numeric = (at(plus) - at(minus)) / (2.0 * f64::from(h));
            let got = f64::from(analytic[index]);
            let scale = numeric.abs().max(got.abs()).max(1e-2);
            assert!((numeric - got).abs() / scale < 0.05, "dI[{index}]: autodiff {got}, finite differences {numeric}");
            checked += 1;
        }
        assert_eq!(checked, 3 * m);
    }

    fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
        tensor.into_data().try_to_vec::<f32>().expect("f32")
    }

    #[test]
    fn the_equal_attention_variant_flattens_only_the_hypergraph_attention() {
        let device = Device::flex();
        device.seed(5);
        let config = fixtures::model_config(Preset::Full);
        let learned = Encoder::new(&config, &device);
        let (b, n, m) = (1, 4, config.max_hyperedges);
        let window = Tensor::<4>::random([b, n, config.encoding_horizon, 2], Distribution::Normal(0.0, 2.0), &device);
        let mask = Tensor::<2>::ones([b, n], &device);
        let incidence = Tensor::<3>::random([b, n, m], Distribution::Uniform(0.2, 0.8), &device);
        let run = |attention: Attention| {
            let encoder = Encoder { attention, ..learned.clone() };
            let code = encoder.pairwise(window.clone(), mask.clone());
            let group = encoder.group(&code, incidence.clone());
            (values(code.alpha), values(code.v1), values(group))
        };
        let (full, paper, both) = (run(Attention::Learned), run(Attention::EqualHypergraph), run(Attention::Equal));
        // The preset is the paper's row.
        assert_eq!(fixtures::model_config(Preset::EqualAttention).attention, Attention::EqualHypergraph);
        // Graph attention untouched: the same alpha_ij and node codes as the full model ...
        assert_eq!((&paper.0, &paper.1), (&full.0, &full.1));
        // ... and those learned weights are not equal shares (each row of 3 neighbours).
        let shares: Vec<f32> = full.0.iter().map(|&a| if a > 0.0 { 1.0 / 3.0 } else { 0.0 }).collect();
        assert!(full.0.iter().zip(&shares).any(|(a, s)| (a - s).abs() > 1e-3), "{:?}", full.0);
        assert_eq!(
            both.0.iter().map(|a| (a * 1e4).round()).collect::<Vec<_>>(),
            shares.iter().map(|a| (a * 1e4).round()).collect::<Vec<_>>()
        );
        // Hypergraph attention flattened: its weights are not read at all (other weights,
        // the same hyperedge logits), where the full model's logits depend on them.
        device.seed(6);
        let other = Encoder::new(&config, &device);
        let swapped = |attention: Attention| {
            let encoder = Encoder {
                attention,
                hyper_a: other.hyper_a.clone(),
                hyper_w1: other.hyper_w1.clone(),
                hyper_w2: other.hyper_w2.clone(),
                ..learned.clone()
            };
            let code = encoder.pairwise(window.clone(), mask.clone());
            values(encoder.group(&code, incidence.clone()))
        };
        assert_eq!(swapped(Attention::EqualHypergraph), paper.2);
        assert_ne!(swapped(Attention::Learned), full.2);
    }

    fn code_without_grad(code: &PairwiseCode) -> PairwiseCode {
        PairwiseCode {
            v_self: code.v_self.clone().inner(),
            v1: code.v1.clone().inner(),
            alpha: code.alpha.clone().inner(),
            edge_logits: code.edge_logits.clone().inner(),
            membership_logits: code.membership_logits.clone().inner(),
            node_mask: code.node_mask.clone().inner(),
            edge_mask: code.edge_mask.clone().inner(),
        }
    }
}
