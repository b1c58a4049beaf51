//! Fused CPU kernels for inference: GRU-CG / GRU-HG (Section IV-D) and the decoder's per-type edge functions (eq. agg).
//! Used where no gradient is needed on burn-flex (evaluation, serving); training keeps burn's differentiable ops.
//!
//! burn-flex runs every op as its own pass over memory, with scalar libm `exp` and
//! `tanh`. These kernels copy a module's weights to the host once per rollout and
//! compute on host buffers with `gemm` (the crate burn-flex itself multiplies with)
//! and plain loops, compiled for AVX-512 / AVX2 with runtime detection so they
//! vectorise. Each is tested against the burn modules it replaces.

/// Branch-free exp, sigmoid and tanh that vectorise.
mod activation;
/// `y = x W + b` on host buffers, and the gemm call under it.
pub mod dense;
/// The encoder's deterministic part (eq. graph_attention and the second edge round).
pub mod encoder;
/// The stacked GRU.
pub mod gru;
/// The MLPs.
pub mod mlp;
/// The split pair MLP on chosen pairs.
pub mod pairs;

use burn::tensor::Tensor;

pub use activation::{Kernel, sigmoid, tanh, vectorised};
pub use encoder::HostEncoder;
pub use gru::{HostGru, HostGruState};
pub use pairs::HostPairMlp;

/// Why a module cannot run on the host kernels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HostError {
    /// The kernel implements burn's `reset_after = true` form only.
    #[error("GRU layer {0}: only reset_after = true (PyTorch's form) has a host kernel")]
    ResetBefore(usize),
    /// A parameter's values could not be read as f32.
    #[error("parameters are not f32: {0}")]
    Dtype(String),
}

/// A tensor's values on the host, row-major.
///
/// # Panics
/// If the tensor is not f32 (the predictor's tensors all are).
pub fn to_host<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor.into_data().try_to_vec::<f32>().expect("the predictor's tensors are f32")
}
