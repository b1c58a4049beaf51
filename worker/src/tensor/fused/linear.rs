//! `y = x W + b` on rows as one differentiable op: every linear layer of the predictor's MLPs and GRUs (Section IV).
//! Products on `gemm` (transposes by strides, no copies), outputs allocated once; backward dx = dy Wᵀ, dW = xᵀ dy, db = Σ dy.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Dispatch, Flex, TensorMetadata, backend_extension};
use burn::tensor::Tensor;

use super::flex::{tensor, values};
use crate::tensor::kernels::dense::{Operand, Threads, gemm_into};

/// The fused linear op, on flex with and without autodiff.
#[backend_extension(Flex, Autodiff)]
pub trait LinearOps: Backend {
    /// `x W + b` for `x` `[rows, d_in]`, `W` `[d_in, d_out]`, `b` `[d_out]`.
    fn fused_linear(x: FloatTensor<Self>, weight: FloatTensor<Self>, bias: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// `x W + b` (`[rows, d_in]`, `[d_in, d_out]`, `[d_out]` -> `[rows, d_out]`), differentiable in all three.
///
/// # Panics
/// If the tensors are not f32 on flex or their shapes disagree.
pub fn linear(x: Tensor<2>, weight: Tensor<2>, bias: Tensor<1>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as LinearOps>::fused_linear(
        x.into_dispatch(),
        weight.into_dispatch(),
        bias.into_dispatch(),
    ))
}

impl LinearOps for Flex {
    fn fused_linear(x: FlexTensor, weight: FlexTensor, bias: FlexTensor) -> FlexTensor {
        forward(&x, &weight, &bias)
    }
}

impl<C: CheckpointStrategy> LinearOps for Autodiff<Flex, C> {
    fn fused_linear(x: FloatTensor<Self>, weight: FloatTensor<Self>, bias: FloatTensor<Self>) -> FloatTensor<Self> {
        let prepared = LinearBackward.prepare::<C>([x.node(), weight.node(), bias.node()]).compute_bound().stateful();
        let output = forward(x.primitive(), weight.primitive(), bias.primitive());
        match prepared {
            OpsKind::Tracked(prep) => prep.finish((x.into_primitive(), weight.into_primitive()), output),
            OpsKind::UnTracked(prep) => prep.finish(output),
        }
    }
}

/// The backward step of [`LinearOps::fused_linear`]; its state is (x, W).
#[derive(Debug)]
struct LinearBackward;

impl Backward<Flex, 3> for LinearBackward {
    type State = (FlexTensor, FlexTensor);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_weight, node_bias] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (x, weight) = ops.state;
        let Shapes { rows, d_in, d_out } = shapes(&x, &weight);
        let (x, weight, dy) = (values(&x), values(&weight), values(&grad));
        if let Some(node) = node_x {
            // dx = dy Wᵀ: Wᵀ is W read with its strides swapped.
            let dx = product(Operand::rows(&dy, d_out), Operand::transposed(&weight, d_out), rows, d_out, d_in);
            grads.register::<Flex>(node.id, tensor(dx, [rows, d_in]));
        }
        if let Some(node) = node_weight {
            // dW = xᵀ dy, the sum over rows in one product.
            let dw = product(Operand::transposed(&x, d_in), Operand::rows(&dy, d_out), d_in, rows, d_out);
            grads.register::<Flex>(node.id, tensor(dw, [d_in, d_out]));
        }
        if let Some(node) = node_bias {
            let mut db = vec![0.0f32; d_out];
            for row in dy.chunks_exact(d_out.max(1)) {
                db.iter_mut().zip(row).for_each(|(sum, g)| *sum += g);
            }
            grads.register::<Flex>(node.id, FlexTensor::from_data(burn::tensor::TensorData::new(db, [d_out])));
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Shapes {
    rows: usize,
    d_in: usize,
    d_out: usize,
}

/// The product's sizes, checked.
fn shapes(x: &FlexTensor, weight: &FlexTensor) -> Shapes {
    let [rows, d_in] = x.shape().dims::<2>();
    let [w_in, d_out] = weight.shape().dims::<2>();
    assert_eq!(d_in, w_in, "fused_linear: x [{rows}, {d_in}] against W [{w_in}, {d_out}]");
    Shapes { rows, d_in, d_out }
}

fn forward(x: &FlexTensor, weight: &FlexTensor, bias: &FlexTensor) -> FlexTensor {
    let Shapes { rows, d_in, d_out } = shapes(x, weight);
    let b = values(bias);
    assert_eq!(b.len(), d_out, "fused_linear: bias of {} for {d_out} outputs", b.len());
    // The bias rows first, then the product added to them: the output is written once
    // before gemm instead of zeroed, copied and added to.
    let mut out: Vec<f32> = Vec::with_capacity(rows * d_out);
    for _ in 0..rows {
        out.extend_from_slice(&b);
    }
    accumulate(&mut out, Operand::rows(&values(x), d_in), Operand::rows(&values(weight), d_out), rows, d_in, d_out);
    tensor(out, [rows, d_out])
}

/// `a b` (`[m, k]` by `[k, n]`), a new row-major buffer (written by gemm, never zeroed first;
/// large products over the rayon pool).
fn product(a: Operand<'_>, b: Operand<'_>, m: usize, k: usize, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(m * n);
    if k == 0 {
        out.resize(m * n, 0.0);
        return out;
    }
    // SAFETY: the spare capacity holds m n elements and is not read (read_dst = false);
    // gemm then wrote every one of them.
    unsafe {
        gemm_into(out.spare_capacity_mut().as_mut_ptr().cast::<f32>(), false, a, b, m, k, n, Threads::PoolWhenLarge);
        out.set_len(m * n);
    }
    out
}

/// `out += a b` with `out` row-major `[m, n]` (large products over the rayon pool).
///
/// # Panics
/// If a buffer's length does not match its shape.
fn accumulate(out: &mut [f32], a: Operand<'_>, b: Operand<'_>, m: usize, k: usize, n: usize) {
    assert_eq!(out.len(), m * n, "fused_linear: output buffer");
    // SAFETY: `out` holds m n initialised elements (checked above).
    unsafe { gemm_into(out.as_mut_ptr(), true, a, b, m, k, n, Threads::PoolWhenLarge) };
}

#[cfg(test)]
mod tests {
    use burn::nn::LinearConfig;
    use burn::tensor::{Device, Distribution, Gradients};

    use super::*;
    use crate::tensor::fused::testing::assert_close;

    fn values(tensor: Tensor<2>) -> Vec<f32> {
        tensor.into_data().try_to_vec::<f32>().expect("f32")
    }

    /// A weighted sum of the outputs, differentiated: the fused op and burn-nn's
    /// `Linear` give the same outputs and gradients for x, W and b.
    #[test]
    fn the_fused_linear_is_burns_linear_with_its_gradients() {
        let device = Device::flex().autodiff();
        let layer = LinearConfig::new(5, 7).init(&device);
        let x = Tensor::<2>::random([13, 5], Distribution::Uniform(-2.0, 2.0), &device).require_grad();
        let c = Tensor::<2>::random([13, 7], Distribution::Uniform(-1.0, 1.0), &device);
        let bias = layer.bias.as_ref().expect("bias").val();
        let want = layer.forward(x.clone());
        let got = linear(x.clone(), layer.weight.val(), bias.clone());
        assert_close("y", &values(want.clone()), &values(got.clone()));
        let (want, got) = ((want * c.clone()).sum().backward(), (got * c).sum().backward());
        let grad = |tensor: Tensor<2>, grads: &Gradients| values(tensor.grad(grads).expect("a gradient"));
        assert_close("dx", &grad(x.clone(), &want), &grad(x, &got));
        assert_close("dW", &grad(layer.weight.val(), &want), &grad(layer.weight.val(), &got));
        let bias_grad = |grads: &Gradients| values(bias.grad(grads).expect("a gradient").unsqueeze::<2>());
        assert_close("db", &bias_grad(&want), &bias_grad(&got));
    }

    /// Without autodiff the op is the same product, and zero rows give zero rows.
    #[test]
    fn the_fused_linear_runs_on_plain_flex_and_on_no_rows() {
        let device = Device::flex();
        let layer = LinearConfig::new(3, 4).init(&device);
        let bias = layer.bias.as_ref().expect("bias").val();
        let x = Tensor::<2>::random([6, 3], Distribution::Default, &device);
        assert_close("y", &values(layer.forward(x.clone())), &values(linear(x, layer.weight.val(), bias.clone())));
        let empty = linear(Tensor::<2>::zeros([0, 3], &device), layer.weight.val(), bias);
        assert_eq!(empty.dims(), [0, 4]);
    }
}
