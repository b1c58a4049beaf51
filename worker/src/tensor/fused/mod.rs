//! Differentiable fused ops for training on flex: burn backend extensions with hand-written backward passes.
//! They replace chains of burn ops in the GRUs (Section IV-D's evolution, Section V's policy) and the linear layers.
//!
//! burn-flex runs each op as its own pass over memory with its own autodiff node, and
//! allocates each product's output zeroed and then copied (to align it). These ops
//! compute on host slices with `gemm` and the host kernels' vectorising activations,
//! allocate their outputs once, and differentiate by hand; each is tested against the
//! burn ops it replaces, values and gradients. The helpers here ([`dense`],
//! [`product`]; used by the predictor's `nn.rs` and the nav network) fall back to
//! burn's ops on any other backend.

/// Host views of flex tensors and back.
mod flex;
/// The GRU gates: h' from the input and recurrent products and h.
pub mod gru_gates;
/// A burn-nn GRU layer stepped on the fused ops.
pub mod gru_layer;
/// `y = x W + b` on rows.
pub mod linear;

use burn::nn::Linear;
use burn::tensor::{Device, Tensor};

pub use gru_gates::gru_gates;
pub use gru_layer::GruLayer;
pub use linear::linear;

/// Whether the fused ops run on `device`: flex, with or without autodiff.
pub fn runs_on(device: &Device) -> bool {
    *device == Device::flex() || *device == Device::flex().autodiff()
}

/// `layer` on the last axis of `x`: the fused [`linear`] op where it runs (flex), else
/// burn-nn's `Linear`; the same values.
pub fn dense<const D: usize>(layer: &Linear, x: Tensor<D>) -> Tensor<D> {
    if !runs_on(&x.device()) {
        return layer.forward(x);
    }
    let bias = bias_of(layer);
    on_rows(x, |rows| linear(rows, layer.weight.val(), bias))
}

/// `x W` without a bias (`x` `[rows, d_in]`, `W` `[d_in, d_out]`): the fused [`linear`]
/// op where it runs, burn's matmul elsewhere.
pub fn product(x: Tensor<2>, weight: Tensor<2>) -> Tensor<2> {
    match runs_on(&x.device()) {
        true => {
            let zeros = Tensor::zeros([weight.dims()[1]], &x.device());
            linear(x, weight, zeros)
        }
        false => x.matmul(weight),
    }
}

/// A layer's bias, zeros where it has none.
pub fn bias_of(layer: &Linear) -> Tensor<1> {
    match &layer.bias {
        Some(bias) => bias.val(),
        None => Tensor::zeros([layer.weight.dims()[1]], &layer.weight.device()),
    }
}

/// `f` on `x` flattened to `[rows, last axis]`, reshaped back with `f`'s last axis.
pub fn on_rows<const D: usize>(x: Tensor<D>, f: impl FnOnce(Tensor<2>) -> Tensor<2>) -> Tensor<D> {
    let mut dims = x.dims();
    let d_in = dims[D - 1];
    let rows = dims[..D - 1].iter().product();
    let y = f(x.reshape([rows, d_in]));
    dims[D - 1] = y.dims()[1];
    y.reshape(dims)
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
