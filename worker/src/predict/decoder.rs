//! The decoder: relation-based prediction of one period's displacements (Section IV-C).
//! Implements eq. agg (per-type edge and hyperedge functions, node update) and f_output with mu_{t+1} = x_t + dx_t.
//!
//! Type 0 of both relation kinds is "no relation": it has no function and sends
//! no message, and the other types' messages are averaged over (types - 1)
//! (NRI lineage, NOTES.md section 1). Messages along edges are summed over the
//! real neighbours j != i, hyperedge messages over the hyperedges a node belongs
//! to, as eq. agg writes them.

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

use super::config::ModelConfig;
use super::encoder::PairwiseCode;
use super::host::pairs::Pair;
use super::host::{HostError, HostPairMlp};
use super::nn::{Mlp, PairMlp, Pairs};
use crate::tensor::to_host;

/// The decoder's modules. Should be created with [`Decoder::new`].
#[derive(Module, Debug)]
pub struct Decoder {
    /// f~^l_CG,e for the edge types l = 1..L_CG - 1, on [v^1_i, v^1_j].
    pub edge_fns: Vec<PairMlp>,
    /// f~^l'_HG,e for the hyperedge types l' = 1..L_HG - 1, on the member sum of v^1.
    pub hyperedge_fns: Vec<Mlp>,
    /// f~_v: node update on [v^self, edge messages, hyperedge messages].
    pub node: Mlp,
    /// f~_output: the period's displacement means from v~.
    pub output: Mlp,
    /// Frames decoded per call.
    pub period: usize,
}

/// The relations one decoding step uses; `None` for an absent branch.
#[derive(Debug, Clone)]
pub struct Relations {
    /// z_CG edge-type samples, `[batch, n, n, edge_types]`.
    pub edges: Option<Tensor<4>>,
    /// I_HG incidence sample, `[batch, n, M]`, and z_HG, `[batch, M, hyperedge_types]`.
    pub hyperedges: Option<(Tensor<3>, Tensor<3>)>,
}

impl Decoder {
    /// The decoder of `config`.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let h = config.hidden;
        Self {
            edge_fns: (1..config.edge_types).map(|_| PairMlp::new(2 * h, h, h, 3, device)).collect(),
            hyperedge_fns: (1..config.hyperedge_types).map(|_| Mlp::new(2 * h, h, h, 3, device)).collect(),
            // The paper's f~_v reads the two message sums; v^self is added as NRI's
            // decoder does (skip connection), so a node without relations still moves.
            node: Mlp::new(3 * h, h, h, 3, device),
            output: Mlp::new(h, h, config.period() * 2, 2, device),
            period: config.period(),
        }
    }

    /// The per-type edge functions copied to the host for [`Decoder::forward`]'s sparse path.
    pub fn host_edge_fns(&self) -> Result<HostEdgeFns, HostError> {
        Ok(HostEdgeFns { fns: self.edge_fns.iter().map(HostPairMlp::new).collect::<Result<_, _>>()? })
    }

    /// Displacement means dx for the next `period` frames of every agent.
    ///
    /// The per-type edge functions read `pairs`: `code` itself, or, where `code`'s
    /// rows are K sample-major copies of one encoding (the first relational step of
    /// an evaluation), that encoding's `batch` rows, so the O(N^2) functions run
    /// once for all K samples and only the sampled edge types differ per sample.
    ///
    /// # Shapes
    /// - `code`: the encoder's output for `k * batch` rows; `pairs`: for `batch` rows
    /// - output: `[k * batch, n, period, 2]`
    ///
    /// # Panics
    /// With `host` (burn-flex without autodiff only: it reads the tensors on the
    /// host), each edge-type function runs only on the edges whose sample has
    /// weight on that type, once per distinct (window, i, j): with hard samples
    /// (evaluation) that is one function per edge instead of all L_CG - 1 of them,
    /// and none for "no relation". The result is the same (types with weight 0 add 0).
    ///
    /// # Panics
    /// If `code`'s rows are not a multiple of `pairs`' rows.
    pub fn forward(
        &self,
        code: &PairwiseCode,
        pairs: &PairwiseCode,
        relations: &Relations,
        host: Option<&HostEdgeFns>,
    ) -> Tensor<4> {
        let [rows, n, h] = code.v_self.dims();
        let batch = pairs.v1.dims()[0];
        assert_eq!(rows % batch, 0, "{rows} rows are not copies of {batch}");
        let k = rows / batch;
        let device = code.v_self.device();
        // sum_{j != i} e~_CG,ij with e~_CG,ij = sum_l z_ij,l f~^l_CG,e([v^1_i, v^1_j]), as one
        // matmul over (j, l): [k, (j, l)] weights times [(j, l), h] messages for each (row, i).
        let edge_messages = match (&relations.edges, host) {
            (Some(z), Some(host)) => host.messages(z, code, pairs),
            // One sample per window (training): the edge functions on the real pairs only.
            (Some(z), None) if k == 1 => {
                let pairs_at = Pairs::of(&code.edge_mask);
                let types = self.edge_fns.len();
                let z = pairs_at.rows(z.clone().narrow(3, 1, types)); // [P, L]
                let v1 = &pairs.v1;
                let sums = self.edge_fns.iter().enumerate().map(|(index, f)| {
                    let weights = z.clone().narrow(1, index, 1).reshape([pairs_at.len()]); // [P]
                    f.weighted_sum_at(v1.clone(), v1.clone(), &pairs_at, (None, None), weights) // [batch, n, h]
                });
                match sums.reduce(|sum, next| sum + next) {
                    Some(sum) => sum.div_scalar(types as f64), // [batch, n, h]
                    None => Tensor::zeros([rows, n, h], &device),
                }
            }
            (Some(z), None) => {
                let types = self.edge_fns.len();
                let messages: Vec<Tensor<4>> =
                    self.edge_fns.iter().map(|f| f.forward(pairs.v1.clone(), pairs.v1.clone(), None, None)).collect();
                let messages = Tensor::stack::<5>(messages, 3).reshape([batch * n, n * types, h]); // [batch n, n L, h]
                let weights = z.clone().narrow(3, 1, types) * code.edge_mask.clone().unsqueeze_dim::<4>(3); // [k batch, n, n, L]
                let weights = weights.reshape([k, batch * n, n * types]).swap_dims(0, 1); // [batch n, k, n L]
                let sum = weights.matmul(messages).swap_dims(0, 1).reshape([rows, n, h]); // [k batch, n, h]
                sum.div_scalar(types as f64)
            }
            (None, _) => Tensor::zeros([rows, n, h], &device),
        };
        // sum_{m: i in H_m} e~_HG,m with e~_HG,m = sum_l' z_m,l' f~^l'_HG,e(sum_{i in H_m} v^1_i).
        let hyperedge_messages = match &relations.hyperedges {
            Some((incidence, z)) => {
                let members = incidence.clone().swap_dims(1, 2).matmul(code.v1.clone()); // [k batch, M, 2h]
                let m = members.dims()[1];
                let mut sum = Tensor::<3>::zeros([rows, m, h], &device);
                for (index, f) in self.hyperedge_fns.iter().enumerate() {
                    let weight = z.clone().narrow(2, index + 1, 1); // [k batch, M, 1]
                    sum = sum + f.forward(members.clone()) * weight; // [k batch, M, h]
                }
                incidence.clone().matmul(sum.div_scalar(self.hyperedge_fns.len() as f64)) // [k batch, n, h]
            }
            None => Tensor::zeros([rows, n, h], &device),
        };
        let v = self.node.forward(Tensor::cat(vec![code.v_self.clone(), edge_messages, hyperedge_messages], 2)); // [k batch, n, h]
        self.output.forward(v).reshape([rows, n, self.period, 2]) // [k batch, n, period, 2]
    }
}

/// [`Decoder::edge_fns`] on the host: the decoder's edge messages computed only
/// where the sampled edge types have weight. Should be created with [`Decoder::host_edge_fns`].
#[derive(Debug, Clone)]
pub struct HostEdgeFns {
    fns: Vec<HostPairMlp>,
}

impl HostEdgeFns {
    /// `sum_{j != i} sum_{l >= 1} z_ij,l f~^l([v^1_i, v^1_j]) / (L_CG - 1)` for every row
    /// of `code`, with the functions read on `pairs`' rows (row r of `code` is a copy of
    /// row r mod batch of `pairs`).
    ///
    /// # Shapes
    /// - `z`: `[rows, n, n, edge_types]`; output: `[rows, n, h]`
    fn messages(&self, z: &Tensor<4>, code: &PairwiseCode, pairs: &PairwiseCode) -> Tensor<3> {
        let [rows, n, _, types] = z.dims();
        let batch = pairs.v1.dims()[0];
        let z_host = to_host(z.clone());
        let mask = to_host(code.edge_mask.clone());
        let v1 = to_host(pairs.v1.clone());
        let h = self.fns.first().map_or(0, HostPairMlp::d_output);
        let mut sum = vec![0.0f32; rows * n * h];
        let mut index = vec![u32::MAX; batch * n * n];
        let (mut unique, mut uses, mut messages) = (Vec::new(), Vec::new(), Vec::new());
        for (offset, f) in self.fns.iter().enumerate() {
            let l = offset + 1; // type 0, "no relation", has no function
            index.fill(u32::MAX);
            unique.clear();
            uses.clear();
            for r in 0..rows {
                let b = r % batch;
                for i in 0..n {
                    for j in 0..n {
                        let edge = (r * n + i) * n + j;
                        let weight = z_host[edge * types + l] * mask[edge];
                        if weight == 0.0 {
                            continue;
                        }
                        let key = (b * n + i) * n + j;
                        if index[key] == u32::MAX {
                            index[key] = unique.len() as u32;
                            unique.push(Pair::new(b * n + i, b * n + j));
                        }
                        uses.push((r * n + i, index[key] as usize, weight));
                    }
                }
            }
            if unique.is_empty() {
                continue;
            }
            let projected = f.project(&v1, batch * n, &v1, batch * n);
            f.forward(&projected, &unique, &mut messages); // [unique, h]
            for &(receiver, message, weight) in &uses {
                let target = &mut sum[receiver * h..(receiver + 1) * h];
                for (t, m) in target.iter_mut().zip(&messages[message * h..(message + 1) * h]) {
                    *t += weight * m;
                }
            }
        }
        let scale = 1.0 / self.fns.len().max(1) as f32;
        sum.iter_mut().for_each(|v| *v *= scale);
        Tensor::from_data(TensorData::new(sum, [rows, n, h]), &z.device())
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::Distribution;
    use burn::tensor::activation::softmax;

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::encoder::Encoder;
    use crate::predict::fixtures;

    /// The gradient that reaches each hyperedge's memberships (the incidence sample's
    /// column), at initialisation, when the hyperedges' types are `z` `[1, M, L_HG]`.
    fn membership_gradients(z: impl Fn(usize, usize) -> Tensor<3>) -> Vec<f32> {
        let device = Device::flex().autodiff();
        device.seed(3);
        let config = fixtures::model_config(Preset::Full);
        let (n, m, types) = (4, config.max_hyperedges, config.hyperedge_types);
        let (encoder, decoder) = (Encoder::new(&config, &device), Decoder::new(&config, &device));
        let window = Tensor::<4>::random([1, n, config.encoding_horizon, 2], Distribution::Normal(0.0, 1.0), &device);
        let code = encoder.pairwise(window, Tensor::<2>::ones([1, n], &device));
        let incidence = Tensor::<3>::random([1, n, m], Distribution::Uniform(0.2, 0.8), &device).require_grad();
        let relations = Relations { edges: None, hyperedges: Some((incidence.clone(), z(m, types))) };
        let out = decoder.forward(&code, &code, &relations, None);
        let weights = Tensor::<4>::random(out.dims(), Distribution::Normal(0.0, 1.0), &device);
        let grads = (out * weights).sum().backward();
        let gradient = incidence.grad(&grads).expect("the incidence is differentiated").into_data();
        let gradient = gradient.try_to_vec::<f32>().expect("f32");
        (0..m).map(|hyperedge| (0..n).map(|agent| gradient[agent * m + hyperedge].abs()).sum()).collect()
    }

    /// What the hypothesis of the paper's loss losing its groups rests on: the decoder
    /// passes gradient to a hyperedge's memberships only through the types that send a
    /// message. A hyperedge sampled as type 0 ("no hyperedge", no function) gives its
    /// memberships none at all; one of any other type does, and so does a soft sample
    /// (training's Gumbel-softmax), whose every type has some weight. So the more of
    /// the type distribution sits on "no hyperedge", the less the decoder can teach the
    /// incidence, whatever the types' share of the gradient through `encoder.group`.
    #[test]
    fn memberships_learn_from_the_decoder_through_every_type_but_no_hyperedge() {
        let device = Device::flex().autodiff();
        // Hard samples: hyperedge j of type j mod L_HG, so every type is there, 0 included.
        let hard = membership_gradients(|m, types| {
            let one_hot: Vec<f32> =
                (0..m).flat_map(|j| (0..types).map(move |l| f32::from(u8::from(l == j % types)))).collect();
            Tensor::<3>::from_data(TensorData::new(one_hot, [1, m, types]), &device)
        });
        let types = fixtures::model_config(Preset::Full).hyperedge_types;
        assert!(hard.len() >= types, "every type is sampled once: {hard:?}");
        for (hyperedge, &norm) in hard.iter().enumerate() {
            match hyperedge % types {
                0 => assert_eq!(norm, 0.0, "hyperedge {hyperedge} is no hyperedge: no message, no gradient"),
                _ => assert!(norm > 0.0, "hyperedge {hyperedge} sends a message: its memberships learn"),
            }
        }
        let soft = membership_gradients(|m, types| {
            softmax(Tensor::<3>::random([1, m, types], Distribution::Normal(0.0, 1.0), &device), 2)
        });
        assert!(soft.iter().all(|&norm| norm > 0.0), "a soft sample of any type passes gradient: {soft:?}");
    }
}
