//! Host kernels for inference on burn-flex: `y = x W + b` through one `gemm` wrapper and
//! exp, sigmoid and tanh that vectorise; the fused training ops and the predictor's GRU-CG /
//! GRU-HG and edge-function kernels (Section IV-D) are built on them.
//!
//! burn-flex runs every op as its own pass over memory, with scalar libm `exp` and `tanh`.
//! These compute on host buffers with `gemm` (the crate burn-flex itself multiplies with)
//! and plain loops, compiled for AVX-512 / AVX2 with runtime detection so they vectorise.

/// Branch-free exp, sigmoid and tanh that vectorise.
pub mod activation;
/// `y = x W + b` on host buffers, and the gemm call under it.
pub mod dense;

pub use activation::{Kernel, sigmoid, tanh, vectorised};

/// A parameter's values could not be read as f32.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("parameters are not f32: {0}")]
pub struct NotF32(pub String);
