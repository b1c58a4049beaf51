//! The decoder: relation-based prediction of one period's displacements (Section IV-C).
//! Implements eq. agg (per-type edge and hyperedge functions, node update) and f_output with mu_{t+1} = x_t + dx_t.
//!
//! Type 0 of both relation kinds is "no relation": it has no function and sends
//! no message, and the other types' messages are averaged over (types - 1)
//! (NRI lineage, NOTES.md section 1). Messages along edges are summed over the
//! real neighbours j != i, hyperedge messages over the hyperedges a node belongs
//! to, as eq. agg writes them.

use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::config::ModelConfig;
use super::encoder::PairwiseCode;
use super::nn::{Mlp, PairMlp};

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

    /// Displacement means dx for the next `period` frames of every agent.
    ///
    /// # Shapes
    /// - `code`: the encoder's output for `batch` rows
    /// - output: `[batch, n, period, 2]`
    pub fn forward(&self, code: &PairwiseCode, relations: &Relations) -> Tensor<4> {
        let [batch, n, h] = code.v_self.dims();
        let device = code.v_self.device();
        // sum_{j != i} e~_CG,ij with e~_CG,ij = sum_l z_ij,l f~^l_CG,e([v^1_i, v^1_j]).
        let edge_messages = match &relations.edges {
            Some(z) => {
                let mut sum = Tensor::<4>::zeros([batch, n, n, h], &device);
                for (index, f) in self.edge_fns.iter().enumerate() {
                    let weight = z.clone().narrow(3, index + 1, 1); // [batch, n, n, 1]
                    sum = sum + f.forward(code.v1.clone(), code.v1.clone(), None, None) * weight; // [batch, n, n, h]
                }
                let sum = sum.div_scalar(self.edge_fns.len() as f64) * code.edge_mask.clone().unsqueeze_dim::<4>(3);
                sum.sum_dim(2).reshape([batch, n, h]) // [batch, n, h]
            }
            None => Tensor::zeros([batch, n, h], &device),
        };
        // sum_{m: i in H_m} e~_HG,m with e~_HG,m = sum_l' z_m,l' f~^l'_HG,e(sum_{i in H_m} v^1_i).
        let hyperedge_messages = match &relations.hyperedges {
            Some((incidence, z)) => {
                let members = incidence.clone().swap_dims(1, 2).matmul(code.v1.clone()); // [batch, M, 2h]
                let m = members.dims()[1];
                let mut sum = Tensor::<3>::zeros([batch, m, h], &device);
                for (index, f) in self.hyperedge_fns.iter().enumerate() {
                    let weight = z.clone().narrow(2, index + 1, 1); // [batch, M, 1]
                    sum = sum + f.forward(members.clone()) * weight; // [batch, M, h]
                }
                incidence.clone().matmul(sum.div_scalar(self.hyperedge_fns.len() as f64)) // [batch, n, h]
            }
            None => Tensor::zeros([batch, n, h], &device),
        };
        let v = self.node.forward(Tensor::cat(vec![code.v_self.clone(), edge_messages, hyperedge_messages], 2)); // [batch, n, h]
        self.output.forward(v).reshape([batch, n, self.period, 2]) // [batch, n, period, 2]
    }
}
