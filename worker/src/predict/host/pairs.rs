//! The split pair MLP (encoder and decoder edge functions, eq. graph_attention and eq. agg) on chosen pairs, on host buffers.
//! The decoder runs each edge-type function only on the edges sampled with that type.
//!
//! `f([a_i, b_j]) = rest(relu(W_a a_i + b + W_b b_j))`: the two first-layer products
//! are computed once per node ([`HostPairMlp::project`]), and each listed pair adds
//! its two rows, so a pair costs only the remaining layers.

use super::HostError;
use super::dense::{Dense, relu_in_place};
use crate::predict::nn::PairMlp;

/// A [`PairMlp`]'s weights on the host.
#[derive(Debug, Clone)]
pub struct HostPairMlp {
    /// W_a with the first layer's bias.
    left: Dense,
    /// W_b (no bias).
    right: Dense,
    /// The remaining layers, ReLU between them.
    rest: Vec<Dense>,
}

/// The first-layer products of every node, from [`HostPairMlp::project`].
#[derive(Debug, Clone)]
pub struct Projected {
    hidden: usize,
    /// `W_a a_i + b`, `[rows_a, hidden]`.
    left: Vec<f32>,
    /// `W_b b_j`, `[rows_b, hidden]`.
    right: Vec<f32>,
}

impl HostPairMlp {
    /// Copies `mlp`'s weights to the host.
    pub fn new(mlp: &PairMlp) -> Result<Self, HostError> {
        Ok(Self {
            left: Dense::side_by_side(&[&mlp.left])?,
            right: Dense::side_by_side(&[&mlp.right])?,
            rest: mlp.rest.layers.iter().map(|layer| Dense::side_by_side(&[layer])).collect::<Result<_, _>>()?,
        })
    }

    /// Output features.
    pub fn d_output(&self) -> usize {
        self.rest.last().map_or(self.left.d_out, |layer| layer.d_out)
    }

    /// The first layer's two products for the receivers `a` (`[rows_a, d_node]`)
    /// and the senders `b` (`[rows_b, d_node]`), row-major.
    pub fn project(&self, a: &[f32], rows_a: usize, b: &[f32], rows_b: usize) -> Projected {
        let (mut left, mut right) = (Vec::new(), Vec::new());
        self.left.apply(a, rows_a, &mut left);
        self.right.apply(b, rows_b, &mut right);
        Projected { hidden: self.left.d_out, left, right }
    }

    /// The MLP on `[a_i, b_j]` for each listed `(i, j)` (rows of `a` and `b`), written
    /// to `out` as `[pairs, d_output]` row-major (`out` is resized).
    ///
    /// # Panics
    /// If a pair names a row `projected` does not have.
    pub fn forward(&self, projected: &Projected, pairs: &[(usize, usize)], out: &mut Vec<f32>) {
        let h = projected.hidden;
        let mut hidden = Vec::with_capacity(pairs.len() * h);
        for &(i, j) in pairs {
            let (a, b) = (&projected.left[i * h..(i + 1) * h], &projected.right[j * h..(j + 1) * h]);
            hidden.extend(a.iter().zip(b).map(|(x, y)| (x + y).max(0.0)));
        }
        let last = self.rest.len() - 1;
        for (index, layer) in self.rest.iter().enumerate() {
            layer.apply(&hidden, pairs.len(), out);
            if index < last {
                relu_in_place(out);
                std::mem::swap(&mut hidden, out);
            }
        }
        if self.rest.is_empty() {
            *out = hidden;
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution, Tensor};

    use super::*;

    #[test]
    fn chosen_pairs_get_the_values_of_the_pair_mlp_on_all_pairs() {
        let device = Device::flex();
        device.seed(2);
        let mlp = PairMlp::new(6, 16, 5, 3, &device);
        let host = HostPairMlp::new(&mlp).expect("f32 weights");
        let (rows, n) = (2, 4);
        let v = Tensor::<3>::random([rows, n, 6], Distribution::Normal(0.0, 1.0), &device);
        let all: Vec<f32> = mlp.forward(v.clone(), v.clone(), None, None).into_data().try_to_vec().expect("f32"); // [rows, n, n, 5]
        let flat: Vec<f32> = v.into_data().try_to_vec().expect("f32");
        let projected = host.project(&flat, rows * n, &flat, rows * n);
        // Pairs (row, i, j) in any order, repeats allowed.
        let chosen = [(1, 3, 0), (0, 0, 0), (0, 2, 1), (1, 3, 0), (1, 1, 2)];
        let pairs: Vec<(usize, usize)> = chosen.iter().map(|&(r, i, j)| (r * n + i, r * n + j)).collect();
        let mut out = Vec::new();
        host.forward(&projected, &pairs, &mut out);
        assert_eq!(out.len(), chosen.len() * host.d_output());
        for (p, &(r, i, j)) in chosen.iter().enumerate() {
            let want = &all[((r * n + i) * n + j) * 5..][..5];
            for (a, b) in out[p * 5..(p + 1) * 5].iter().zip(want) {
                assert!((a - b).abs() < 1e-5, "pair {p}: host {a}, burn {b}");
            }
        }
    }
}
