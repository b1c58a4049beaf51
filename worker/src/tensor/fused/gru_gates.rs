//! The GRU cell's gate arithmetic (Section IV-D's GRU-CG / GRU-HG, PyTorch's `reset_after` form) as one differentiable op.
//! A burn backend extension on flex with a hand-written backward; the products around it are `fused::linear` ops.
//!
//! burn-nn's `Gru` steps a layer with six products and about twenty element-wise ops,
//! each its own pass over `[rows, hidden]` memory and its own autodiff node, with
//! scalar libm `exp` / `tanh`. Here one pass computes
//! r = σ(a_r), z = σ(a_z), n = tanh(a_n), h' = (1 - z) n + z h with a = i + h_rec
//! except a_n = i_n + r h_n (`i`, `h_rec`: the biased input and recurrent products,
//! gates r | z | n), on the vectorising activations of the host kernels, and keeps
//! r, z, n for one backward pass. Tested against burn's `Gru` (values and gradients).

use burn::backend::TensorMetadata;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Backend, Dispatch, Flex, backend_extension};
use burn::tensor::{Shape, Tensor};

use super::flex::{tensor, values};
use crate::tensor::kernels::{Kernel, sigmoid, tanh, vectorised};

/// The fused gate op, on flex with and without autodiff.
#[backend_extension(Flex, Autodiff)]
pub trait GruGateOps: Backend {
    /// h' from the biased input and recurrent products (`[rows, 3 hidden]` each, gates
    /// r | z | n) and the previous state h (`[rows, hidden]`).
    fn gru_gates(input: FloatTensor<Self>, recurrent: FloatTensor<Self>, state: FloatTensor<Self>)
    -> FloatTensor<Self>;
}

/// h' = GRU gates of `input` and `recurrent` (`[rows, 3 hidden]`, biases included) and
/// `state` (`[rows, hidden]`), differentiable in all three.
///
/// # Panics
/// If the tensors are not f32 on flex or their shapes disagree.
pub fn gru_gates(input: Tensor<2>, recurrent: Tensor<2>, state: Tensor<2>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as GruGateOps>::gru_gates(
        input.into_dispatch(),
        recurrent.into_dispatch(),
        state.into_dispatch(),
    ))
}

impl GruGateOps for Flex {
    fn gru_gates(input: FlexTensor, recurrent: FlexTensor, state: FlexTensor) -> FlexTensor {
        forward(&input, &recurrent, &state, false).0
    }
}

impl<C: CheckpointStrategy> GruGateOps for Autodiff<Flex, C> {
    fn gru_gates(
        input: FloatTensor<Self>,
        recurrent: FloatTensor<Self>,
        state: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let prepared =
            GateBackward.prepare::<C>([input.node(), recurrent.node(), state.node()]).compute_bound().stateful();
        match prepared {
            OpsKind::Tracked(prep) => {
                let (output, gates) = forward(input.primitive(), recurrent.primitive(), state.primitive(), true);
                let gates = gates.expect("forward keeps the gates when asked to");
                let saved = Saved { gates, recurrent: recurrent.into_primitive(), state: state.into_primitive() };
                prep.finish(saved, output)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(forward(input.primitive(), recurrent.primitive(), state.primitive(), false).0)
            }
        }
    }
}

/// The backward step of [`GruGateOps::gru_gates`] on autodiff.
#[derive(Debug)]
struct GateBackward;

/// What the backward pass reads: the gates r | z | n (`[rows, 3 hidden]`), the
/// recurrent products (for h_n) and the previous state.
#[derive(Debug, Clone)]
struct Saved {
    gates: FlexTensor,
    recurrent: FlexTensor,
    state: FlexTensor,
}

impl Backward<Flex, 3> for GateBackward {
    type State = Saved;

    fn backward(self, ops: Ops<Saved, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [input, recurrent, state] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let [d_input, d_recurrent, d_state] = backward(&ops.state, &grad);
        for (node, d) in [(input, d_input), (recurrent, d_recurrent), (state, d_state)] {
            if let Some(node) = node {
                grads.register::<Flex>(node.id, d);
            }
        }
    }
}

/// `[rows, hidden]` of the state, checked against the products' `[rows, 3 hidden]`.
fn dims(input: &FlexTensor, recurrent: &FlexTensor, state: &FlexTensor) -> [usize; 2] {
    let shape = |tensor: &FlexTensor| -> Shape { tensor.shape() };
    let [rows, hidden] = shape(state).dims::<2>();
    assert_eq!(shape(input).dims::<2>(), [rows, 3 * hidden], "gru_gates: input products");
    assert_eq!(shape(recurrent).dims::<2>(), [rows, 3 * hidden], "gru_gates: recurrent products");
    [rows, hidden]
}

/// h' and, when `save`, the gates r | z | n.
fn forward(
    input: &FlexTensor,
    recurrent: &FlexTensor,
    state: &FlexTensor,
    save: bool,
) -> (FlexTensor, Option<FlexTensor>) {
    let [rows, hidden] = dims(input, recurrent, state);
    let (i, hr, h) = (values(input), values(recurrent), values(state));
    let mut out = vec![0.0f32; rows * hidden];
    let mut gates = vec![0.0f32; if save { rows * 3 * hidden } else { 0 }];
    let kernel = Forward { hidden, input: &i, recurrent: &hr, state: &h, out: &mut out, gates: &mut gates };
    vectorised(kernel);
    let gates = save.then(|| tensor(gates, [rows, 3 * hidden]));
    (tensor(out, [rows, hidden]), gates)
}

/// The gradients with respect to the input products, the recurrent products and the state.
fn backward(saved: &Saved, grad: &FlexTensor) -> [FlexTensor; 3] {
    let [rows, hidden] = dims(&saved.gates, &saved.recurrent, &saved.state);
    let (gates, hr, h, g) = (values(&saved.gates), values(&saved.recurrent), values(&saved.state), values(grad));
    assert_eq!(g.len(), rows * hidden, "gru_gates: output gradient");
    let mut d_input = vec![0.0f32; rows * 3 * hidden];
    let mut d_recurrent = vec![0.0f32; rows * 3 * hidden];
    let mut d_state = vec![0.0f32; rows * hidden];
    let kernel = Backwards {
        hidden,
        gates: &gates,
        recurrent: &hr,
        state: &h,
        grad: &g,
        d_input: &mut d_input,
        d_recurrent: &mut d_recurrent,
        d_state: &mut d_state,
    };
    vectorised(kernel);
    [tensor(d_input, [rows, 3 * hidden]), tensor(d_recurrent, [rows, 3 * hidden]), tensor(d_state, [rows, hidden])]
}

/// The forward loop's buffers (row-major).
struct Forward<'a> {
    hidden: usize,
    input: &'a [f32],
    recurrent: &'a [f32],
    state: &'a [f32],
    out: &'a mut [f32],
    /// Empty, or `[rows, 3 hidden]` to keep r | z | n.
    gates: &'a mut [f32],
}

impl Kernel for Forward<'_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        let h = self.hidden;
        // Rows write their gates to `gates`, or all to one scratch row when they are not kept.
        let mut scratch = Vec::new();
        let save = !self.gates.is_empty();
        if !save {
            scratch = vec![0.0f32; 3 * h];
        }
        for (row, out) in self.out.chunks_exact_mut(h).enumerate() {
            let block = row * 3 * h..(row + 1) * 3 * h;
            let (i, hr) = (&self.input[block.clone()], &self.recurrent[block.clone()]);
            let gates = if save { &mut self.gates[block] } else { scratch.as_mut_slice() };
            let previous = &self.state[row * h..(row + 1) * h];
            let (i_r, i_z, i_n) = thirds(i);
            let (h_r, h_z, h_n) = thirds(hr);
            let (g_r, rest) = gates.split_at_mut(h);
            let (g_z, g_n) = rest.split_at_mut(h);
            for u in 0..h {
                let r = sigmoid::<FMA>(i_r[u] + h_r[u]);
                let z = sigmoid::<FMA>(i_z[u] + h_z[u]);
                let n = tanh::<FMA>(i_n[u] + r * h_n[u]);
                out[u] = (1.0 - z) * n + z * previous[u];
                (g_r[u], g_z[u], g_n[u]) = (r, z, n);
            }
        }
    }
}

/// A `[3 hidden]` row's r, z and n blocks.
#[inline(always)]
fn thirds(row: &[f32]) -> (&[f32], &[f32], &[f32]) {
    let h = row.len() / 3;
    (&row[..h], &row[h..2 * h], &row[2 * h..])
}

/// The backward loop's buffers (row-major).
struct Backwards<'a> {
    hidden: usize,
    gates: &'a [f32],
    recurrent: &'a [f32],
    state: &'a [f32],
    grad: &'a [f32],
    d_input: &'a mut [f32],
    d_recurrent: &'a mut [f32],
    d_state: &'a mut [f32],
}

impl Kernel for Backwards<'_> {
    /// With g = ∂L/∂h': ∂n = g (1 - z), ∂z = g (h - n), ∂h = g z; through tanh and σ,
    /// ∂a_n = ∂n (1 - n²), ∂a_z = ∂z z (1 - z), ∂a_r = ∂a_n h_n r (1 - r); the input
    /// products get ∂a, the recurrent ones the same but ∂a_n r for their n block.
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        let h = self.hidden;
        let rows = self.d_state.len() / h.max(1);
        for row in 0..rows {
            let block = row * 3 * h..(row + 1) * 3 * h;
            let (gates, hr) = (&self.gates[block.clone()], &self.recurrent[block.clone()]);
            let (d_in, d_rec) = (&mut self.d_input[block.clone()], &mut self.d_recurrent[block]);
            let (previous, g) = (&self.state[row * h..(row + 1) * h], &self.grad[row * h..(row + 1) * h]);
            let d_state = &mut self.d_state[row * h..(row + 1) * h];
            let ((r, z, n), h_n) = (thirds(gates), &hr[2 * h..]);
            let (di_r, rest) = d_in.split_at_mut(h);
            let (di_z, di_n) = rest.split_at_mut(h);
            let (dh_r, rest) = d_rec.split_at_mut(h);
            let (dh_z, dh_n) = rest.split_at_mut(h);
            for u in 0..h {
                let d_an = g[u] * (1.0 - z[u]) * (1.0 - n[u] * n[u]);
                let d_az = g[u] * (previous[u] - n[u]) * z[u] * (1.0 - z[u]);
                let d_ar = d_an * h_n[u] * r[u] * (1.0 - r[u]);
                (di_r[u], di_z[u], di_n[u]) = (d_ar, d_az, d_an);
                (dh_r[u], dh_z[u], dh_n[u]) = (d_ar, d_az, d_an * r[u]);
                d_state[u] = g[u] * z[u];
            }
        }
    }
}
