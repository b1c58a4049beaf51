//! Differentiable fused ops for training on flex: burn backend extensions with hand-written backward passes.
//! They replace chains of burn ops in the evolution GRUs (Section IV-D) and the MLPs' linear layers (Section IV).
//!
//! burn-flex runs each op as its own pass over memory with its own autodiff node, and
//! allocates each product's output zeroed and then copied (to align it). These ops
//! compute on host slices with `gemm` and the host kernels' vectorising activations,
//! allocate their outputs once, and differentiate by hand; each is tested against the
//! burn ops it replaces, values and gradients. On other backends the callers use
//! burn's ops (`nn.rs`).

/// Host views of flex tensors and back.
mod flex;
/// The GRU gates: h' from the input and recurrent products and h.
pub mod gru_gates;
/// `y = x W + b` on rows.
pub mod linear;

use burn::tensor::Device;

pub use gru_gates::gru_gates;
pub use linear::linear;

/// Whether the fused ops run on `device`: flex, with or without autodiff.
pub fn runs_on(device: &Device) -> bool {
    *device == Device::flex() || *device == Device::flex().autodiff()
}

/// Comparisons for the fused ops' tests.
#[cfg(test)]
pub mod testing {
    /// Asserts `got` equals `want` element by element within 1e-5 relative (1 + |want|).
    pub fn assert_close(name: &str, want: &[f32], got: &[f32]) {
        let worst = want.iter().zip(got).map(|(a, b)| (a - b).abs() / (1.0 + a.abs())).fold(0.0f32, f32::max);
        assert!(want.len() == got.len() && worst < 1e-5, "{name}: worst relative error {worst}");
    }
}
