//! [`Encoder::pairwise`] on host buffers: f_h, eq. graph_attention, the first-round edge and node updates,
//! the second-round edge logits e^2_CG and f_PIM (Section IV-B), for rollouts that need no gradient.
//!
//! The same equations as the burn version, in the same order; what changes is that
//! each pair MLP builds its first layer's activations in one pass (the two per-node
//! products scaled and added with the bias) and the attention-weighted sum over
//! senders reads the edge features once, instead of a pass over `[batch, n, n, h]`
//! per op.

use burn::tensor::{Tensor, TensorData};

use super::HostError;
use super::mlp::HostMlp;
use super::pairs::{HostPairMlp, Pair};
use crate::predict::config::Attention;
use crate::predict::encoder::{EPS, Encoder, LEAKY_SLOPE, PairwiseCode};
use crate::tensor::kernels::dense::Dense;
use crate::tensor::to_host;

/// An [`Encoder`]'s pairwise part on the host. Should be created with [`HostEncoder::new`].
#[derive(Debug, Clone)]
pub struct HostEncoder {
    history: HostMlp,
    attention_w: Dense,
    attention_a: Dense,
    edge1: HostPairMlp,
    node1: HostMlp,
    edge2: HostPairMlp,
    incidence: HostMlp,
    attention: Attention,
}

impl HostEncoder {
    /// Copies the weights of `encoder`'s pairwise part to the host.
    pub fn new(encoder: &Encoder) -> Result<Self, HostError> {
        Ok(Self {
            history: HostMlp::new(&encoder.history)?,
            attention_w: Dense::side_by_side(&[&encoder.attention_w])?,
            attention_a: Dense::side_by_side(&[&encoder.attention_a])?,
            edge1: HostPairMlp::new(&encoder.edge1)?,
            node1: HostMlp::new(&encoder.node1)?,
            edge2: HostPairMlp::new(&encoder.edge2)?,
            incidence: HostMlp::new(&encoder.incidence)?,
            attention: encoder.attention,
        })
    }

    /// What [`Encoder::pairwise`] computes, with the same shapes, on the tensors' device,
    /// except that the edge logits of masked edges (self-loops, padding), which
    /// nothing downstream reads (the decoder and the relation statistics weigh edges
    /// by `edge_mask`), are 0 instead of computed.
    ///
    /// # Panics
    /// If the window's horizon differs from the encoder's, or the tensors are not f32.
    pub fn pairwise(&self, window: Tensor<4>, node_mask: Tensor<2>) -> PairwiseCode {
        let [batch, n, horizon, _] = window.dims();
        let device = window.device();
        let d_window = self.history.d_input();
        assert_eq!(horizon * 4, d_window, "window of {horizon} frames for an encoder of {} frames", d_window / 4);
        let positions = to_host(window);
        let mask = to_host(node_mask.clone());
        let nodes = batch * n;

        // f_h on positions and velocities (the first velocity is zero), t-major: x, y, vx, vy.
        let mut features = Vec::with_capacity(nodes * d_window);
        for node in positions.chunks_exact(horizon * 2) {
            for t in 0..horizon {
                let (x, y) = (node[2 * t], node[2 * t + 1]);
                let (vx, vy) = if t == 0 { (0.0, 0.0) } else { (x - node[2 * t - 2], y - node[2 * t - 1]) };
                features.extend_from_slice(&[x, y, vx, vy]);
            }
        }
        let mut v_self = Vec::new();
        self.history.forward(&features, nodes, &mut v_self);
        let h = self.history.d_output();
        scale_rows(&mut v_self, h, &mask);

        // Both ends real, no self-loops.
        let mut edge_mask = vec![0.0f32; nodes * n];
        for b in 0..batch {
            for i in 0..n {
                for j in 0..n {
                    if i != j {
                        edge_mask[(b * n + i) * n + j] = mask[b * n + i] * mask[b * n + j];
                    }
                }
            }
        }
        let alpha = self.attention(&v_self, &edge_mask, batch, n);

        // e^1_ij on the attention-shared halves, then v^social_i = f^1_CG,v(sum_j alpha_ij e^1_ij).
        // Only real edges: alpha_ij is exactly 0 on the others, so they add nothing.
        let mut pairs = Vec::with_capacity(nodes * n);
        let mut edges = Vec::with_capacity(nodes * n);
        for b in 0..batch {
            for i in 0..n {
                for j in 0..n {
                    let edge = (b * n + i) * n + j;
                    if edge_mask[edge] == 0.0 {
                        continue;
                    }
                    let (a_ij, a_ji) = (alpha[edge], alpha[(b * n + j) * n + i]);
                    let total = a_ij + a_ji + EPS as f32;
                    pairs.push(Pair { a: b * n + i, b: b * n + j, scale_a: a_ij / total, scale_b: a_ji / total });
                    edges.push(edge);
                }
            }
        }
        let projected = self.edge1.project(&v_self, nodes, &v_self, nodes);
        let mut e1 = Vec::new();
        self.edge1.forward(&projected, &pairs, &mut e1); // [real edges, h]
        let mut aggregated = vec![0.0f32; nodes * h];
        for ((pair, &edge), e) in pairs.iter().zip(&edges).zip(e1.chunks_exact(h)) {
            let weight = alpha[edge];
            aggregated[pair.a * h..(pair.a + 1) * h].iter_mut().zip(e).for_each(|(s, e)| *s += weight * e);
        }
        let mut v_social = Vec::new();
        self.node1.forward(&aggregated, nodes, &mut v_social);

        // v^1 = [v^self, v^social] on real agents; e^2_CG on all pairs; f_PIM.
        let d_social = self.node1.d_output();
        let mut v1 = Vec::with_capacity(nodes * (h + d_social));
        for node in 0..nodes {
            let m = mask[node];
            v1.extend(v_self[node * h..(node + 1) * h].iter().map(|v| v * m));
            v1.extend(v_social[node * d_social..(node + 1) * d_social].iter().map(|v| v * m));
        }
        let d1 = h + d_social;
        let projected = self.edge2.project(&v1, nodes, &v1, nodes);
        pairs.iter_mut().for_each(|pair| (pair.scale_a, pair.scale_b) = (1.0, 1.0));
        let mut real_logits = Vec::new();
        self.edge2.forward(&projected, &pairs, &mut real_logits);
        let types = self.edge2.d_output();
        let mut edge_logits = vec![0.0f32; nodes * n * types];
        for (&edge, logits) in edges.iter().zip(real_logits.chunks_exact(types)) {
            edge_logits[edge * types..(edge + 1) * types].copy_from_slice(logits);
        }
        let mut membership_logits = Vec::new();
        self.incidence.forward(&v1, nodes, &mut membership_logits);

        let tensor3 =
            |values: Vec<f32>, last: usize| Tensor::<3>::from_data(TensorData::new(values, [batch, n, last]), &device);
        PairwiseCode {
            v_self: tensor3(v_self, h),
            v1: tensor3(v1, d1),
            alpha: tensor3(alpha, n),
            edge_logits: Tensor::from_data(TensorData::new(edge_logits, [batch, n, n, self.edge2.d_output()]), &device),
            membership_logits: tensor3(membership_logits, self.incidence.d_output()),
            node_mask,
            edge_mask: tensor3(edge_mask, n),
        }
    }

    /// alpha_ij of eq. graph_attention, `[batch, n, n]`: the softmax over real
    /// neighbours j of LeakyReLU(a^T [W v_i, W v_j]) (learned), or equal shares.
    fn attention(&self, v_self: &[f32], edge_mask: &[f32], batch: usize, n: usize) -> Vec<f32> {
        let mut alpha = vec![0.0f32; batch * n * n];
        if self.attention.graph_learned() {
            let (mut projected, mut scores) = (Vec::new(), Vec::new());
            self.attention_w.apply(v_self, batch * n, &mut projected);
            self.attention_a.apply(&projected, batch * n, &mut scores); // [nodes, 2]: receiver, sender
            for b in 0..batch {
                for i in 0..n {
                    let row = &mut alpha[(b * n + i) * n..(b * n + i + 1) * n];
                    let receiver = scores[(b * n + i) * 2];
                    for (j, a) in row.iter_mut().enumerate() {
                        let x = receiver + scores[(b * n + j) * 2 + 1];
                        *a = if x >= 0.0 { x } else { LEAKY_SLOPE as f32 * x };
                    }
                    // weighted_softmax: the max over every j, the weights zero the rest.
                    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let weights = &edge_mask[(b * n + i) * n..(b * n + i + 1) * n];
                    row.iter_mut().zip(weights).for_each(|(a, w)| *a = (*a - max).exp() * w);
                    let total: f32 = row.iter().sum::<f32>() + 1e-10;
                    row.iter_mut().for_each(|a| *a /= total);
                }
            }
        } else {
            for (row, weights) in alpha.chunks_exact_mut(n).zip(edge_mask.chunks_exact(n)) {
                let total: f32 = weights.iter().sum::<f32>() + EPS as f32;
                row.iter_mut().zip(weights).for_each(|(a, w)| *a = w / total);
            }
        }
        alpha
    }
}

/// Multiplies row r of `values` (`[rows, width]`) by `scales[r]`.
fn scale_rows(values: &mut [f32], width: usize, scales: &[f32]) {
    for (row, scale) in values.chunks_exact_mut(width).zip(scales) {
        row.iter_mut().for_each(|v| *v *= scale);
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution};

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::fixtures;

    #[test]
    fn the_host_encoder_computes_what_the_burn_encoder_does() {
        let device = Device::flex();
        device.seed(4);
        for attention in [Attention::Learned, Attention::EqualHypergraph, Attention::Equal] {
            let mut config = fixtures::model_config(Preset::Full);
            config.attention = attention;
            let encoder = Encoder::new(&config, &device);
            let host = HostEncoder::new(&encoder).expect("f32 weights");
            let (b, n) = (3, 5);
            let window =
                Tensor::<4>::random([b, n, config.encoding_horizon, 2], Distribution::Normal(0.0, 2.0), &device);
            // Padded agents in two windows, none in the third.
            let mask = vec![1.0f32, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 0.0];
            let mask = Tensor::<2>::from_data(TensorData::new(mask, [b, n]), &device);
            let want = encoder.pairwise(window.clone(), mask.clone());
            let got = host.pairwise(window, mask);
            let close = |a: Vec<f32>, b: Vec<f32>, what: &str| {
                assert_eq!(a.len(), b.len(), "{what}");
                for (index, (x, y)) in a.iter().zip(&b).enumerate() {
                    assert!(
                        (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                        "{attention:?} {what}[{index}]: host {x}, burn {y}"
                    );
                }
            };
            close(to_host(got.v_self), to_host(want.v_self), "v_self");
            close(to_host(got.v1), to_host(want.v1), "v1");
            close(to_host(got.alpha), to_host(want.alpha), "alpha");
            let real = to_host(want.edge_mask.clone());
            let types = config.edge_types;
            let on_real = |logits: Vec<f32>| -> Vec<f32> {
                logits.chunks_exact(types).zip(&real).flat_map(|(l, &m)| l.iter().map(move |v| v * m)).collect()
            };
            let got_logits = to_host(got.edge_logits);
            assert!(got_logits.chunks_exact(types).zip(&real).all(|(l, &m)| m == 1.0 || l.iter().all(|v| *v == 0.0)));
            close(on_real(got_logits), on_real(to_host(want.edge_logits)), "edge_logits on real edges");
            close(to_host(got.membership_logits), to_host(want.membership_logits), "membership_logits");
            close(to_host(got.edge_mask), to_host(want.edge_mask), "edge_mask");
        }
    }
}
