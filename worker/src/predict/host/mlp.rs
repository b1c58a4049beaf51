//! The predictor's MLPs (f_h, f_CG,v, f_PIM and the pair MLPs' last layers of Section IV) on host buffers.
//! ReLU between layers, the last layer linear, as [`Mlp`](crate::predict::nn::Mlp).

use super::HostError;
use crate::predict::nn::Mlp;
use crate::tensor::kernels::dense::{Dense, add_bias};

/// An [`Mlp`]'s weights on the host.
#[derive(Debug, Clone)]
pub struct HostMlp {
    layers: Vec<Dense>,
}

impl HostMlp {
    /// Copies `mlp`'s weights to the host.
    pub fn new(mlp: &Mlp) -> Result<Self, HostError> {
        Ok(Self { layers: mlp.layers.iter().map(|layer| Dense::side_by_side(&[layer])).collect::<Result<_, _>>()? })
    }

    /// Input features.
    pub fn d_input(&self) -> usize {
        self.layers.first().map_or(0, |layer| layer.d_in)
    }

    /// Output features.
    pub fn d_output(&self) -> usize {
        self.layers.last().map_or(0, |layer| layer.d_out)
    }

    /// The MLP on `rows` rows of `x` (`[rows, d_input]`), written to `out` as
    /// `[rows, d_output]` (`out` is resized).
    pub fn forward(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        let last = self.layers.len().saturating_sub(1);
        let mut hidden = Vec::new();
        for (index, layer) in self.layers.iter().enumerate() {
            // The product, then bias and ReLU in one pass over it.
            layer.product(if index == 0 { x } else { &hidden }, rows, out);
            add_bias(out, &layer.bias, index < last);
            if index < last {
                std::mem::swap(&mut hidden, out);
            }
        }
    }
}
