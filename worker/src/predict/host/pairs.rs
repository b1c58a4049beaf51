//! The split pair MLP (encoder and decoder edge functions, eq. graph_attention and eq. agg) on chosen pairs, on host buffers.
//! The decoder runs each edge-type function only on the edges sampled with that type.
//!
//! `f([s a_i, t b_j]) = rest(relu(s W_a a_i + t W_b b_j + b))`: the two first-layer
//! products are computed once per node ([`HostPairMlp::project`]), and each listed
//! pair adds its two rows with their scales, so a pair costs only the remaining layers.

use super::HostError;
use super::mlp::HostMlp;
use crate::predict::nn::PairMlp;
use crate::tensor::kernels::dense::Dense;

/// A [`PairMlp`]'s weights on the host.
#[derive(Debug, Clone)]
pub struct HostPairMlp {
    /// W_a and the first layer's bias.
    left: Dense,
    /// W_b (no bias).
    right: Dense,
    /// The remaining layers, after a ReLU.
    rest: HostMlp,
}

/// The first-layer products of every node, from [`HostPairMlp::project`].
#[derive(Debug, Clone)]
pub struct Projected {
    hidden: usize,
    /// `W_a a_i`, `[rows_a, hidden]`.
    left: Vec<f32>,
    /// `W_b b_j`, `[rows_b, hidden]`.
    right: Vec<f32>,
}

/// One pair: the rows of `a` and `b` and the scales of their two halves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pair {
    /// Row of the receiver in `a`.
    pub a: usize,
    /// Row of the sender in `b`.
    pub b: usize,
    /// Scale of `a_i`.
    pub scale_a: f32,
    /// Scale of `b_j`.
    pub scale_b: f32,
}

impl Pair {
    /// The pair `(a, b)` with both halves unscaled.
    pub fn new(a: usize, b: usize) -> Self {
        Self { a, b, scale_a: 1.0, scale_b: 1.0 }
    }
}

impl HostPairMlp {
    /// Copies `mlp`'s weights to the host.
    pub fn new(mlp: &PairMlp) -> Result<Self, HostError> {
        Ok(Self {
            left: Dense::side_by_side(&[&mlp.left])?,
            right: Dense::side_by_side(&[&mlp.right])?,
            rest: HostMlp::new(&mlp.rest)?,
        })
    }

    /// Output features.
    pub fn d_output(&self) -> usize {
        self.rest.d_output()
    }

    /// The first layer's two products (without the bias) for the receivers `a`
    /// (`[rows_a, d_node]`) and the senders `b` (`[rows_b, d_node]`), row-major.
    pub fn project(&self, a: &[f32], rows_a: usize, b: &[f32], rows_b: usize) -> Projected {
        let (mut left, mut right) = (Vec::new(), Vec::new());
        self.left.product(a, rows_a, &mut left);
        self.right.product(b, rows_b, &mut right);
        Projected { hidden: self.left.d_out, left, right }
    }

    /// The MLP on `[s a_i, t b_j]` for each listed pair, written to `out` as
    /// `[pairs, d_output]` row-major (`out` is resized).
    ///
    /// # Panics
    /// If a pair names a row `projected` does not have.
    pub fn forward(&self, projected: &Projected, pairs: &[Pair], out: &mut Vec<f32>) {
        let h = projected.hidden;
        let bias = &self.left.bias;
        let mut hidden = Vec::with_capacity(pairs.len() * h);
        for pair in pairs {
            let (a, b) =
                (&projected.left[pair.a * h..(pair.a + 1) * h], &projected.right[pair.b * h..(pair.b + 1) * h]);
            let (s, t) = (pair.scale_a, pair.scale_b);
            hidden.extend(a.iter().zip(b).zip(bias).map(|((x, y), c)| (s * x + t * y + c).max(0.0)));
        }
        self.rest.forward(&hidden, pairs.len(), out);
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
        let scale = Tensor::<3>::random([rows, n, n], Distribution::Default, &device);
        let all: Vec<f32> = mlp
            .forward(v.clone(), v.clone(), Some(scale.clone()), Some(scale.clone().swap_dims(1, 2)))
            .into_data()
            .try_to_vec()
            .expect("f32"); // [rows, n, n, 5]
        let flat: Vec<f32> = v.into_data().try_to_vec().expect("f32");
        let scales: Vec<f32> = scale.into_data().try_to_vec().expect("f32");
        let projected = host.project(&flat, rows * n, &flat, rows * n);
        // Pairs (row, i, j) in any order, repeats allowed.
        let chosen = [(1, 3, 0), (0, 0, 0), (0, 2, 1), (1, 3, 0), (1, 1, 2)];
        let pairs: Vec<Pair> = chosen
            .iter()
            .map(|&(r, i, j)| Pair {
                a: r * n + i,
                b: r * n + j,
                scale_a: scales[(r * n + i) * n + j],
                scale_b: scales[(r * n + j) * n + i],
            })
            .collect();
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
