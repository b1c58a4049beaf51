//! One burn-nn `Gru` layer stepped on the fused ops: the evolution GRUs of the predictor
//! (Section IV-D) and the navigator's GRU (Section V, the recurrent policy of CrowdNav++).
//!
//! burn-nn steps a layer with six products (input and recurrent, per gate) and about
//! twenty element-wise ops. Here the three gates' weights sit side by side, put there
//! once per layer built, so a step is two [`linear`] products and one [`gru_gates`] pass;
//! and since the input products do not depend on the state, a whole sequence's come
//! from one product over all its steps ([`GruLayer::inputs`]), leaving one product per
//! step. The same values as burn-nn's `Gru` within float rounding (tested, gradients too).

use burn::nn::{Gru, Linear};
use burn::tensor::Tensor;

use super::{bias_of, gru_gates, linear};

/// A layer's W_i, b_i (`[d_in, 3 hidden]`, `[3 hidden]`) and W_h, b_h, gates r | z | n.
#[derive(Debug, Clone)]
pub struct GruLayer {
    input: (Tensor<2>, Tensor<1>),
    recurrent: (Tensor<2>, Tensor<1>),
    hidden: usize,
}

impl GruLayer {
    /// `gru`'s weights side by side (on its device, differentiable to its parameters).
    ///
    /// # Panics
    /// If `gru` is not `reset_after` (PyTorch's form, the fused gates') or clips its state.
    pub fn new(gru: &Gru) -> Self {
        assert!(gru.reset_after && gru.clip.is_none(), "the fused gates are reset_after, unclipped");
        let gates = [&gru.reset_gate, &gru.update_gate, &gru.new_gate];
        Self {
            input: side_by_side(gates.map(|gate| &gate.input_transform)),
            recurrent: side_by_side(gates.map(|gate| &gate.hidden_transform)),
            hidden: gru.d_hidden,
        }
    }

    /// The biased input products of `x` (`[rows, d_in]` -> `[rows, 3 hidden]`); rows may
    /// be any steps of any sequences.
    pub fn inputs(&self, x: Tensor<2>) -> Tensor<2> {
        linear(x, self.input.0.clone(), self.input.1.clone())
    }

    /// h' from `x` (`[rows, d_in]`) and h (zeros when `None`).
    pub fn step(&self, x: Tensor<2>, state: Option<Tensor<2>>) -> Tensor<2> {
        self.step_from(self.inputs(x), state)
    }

    /// h' from the input products [`inputs`](Self::inputs) gave (`[rows, 3 hidden]`) and
    /// h (zeros when `None`: its product is then b_h alone).
    pub fn step_from(&self, inputs: Tensor<2>, state: Option<Tensor<2>>) -> Tensor<2> {
        let [rows, _] = inputs.dims();
        let (recurrent, state) = match state {
            Some(h) => (linear(h.clone(), self.recurrent.0.clone(), self.recurrent.1.clone()), h),
            None => {
                let device = inputs.device();
                let bias = self.recurrent.1.clone().unsqueeze::<2>().expand([rows, 3 * self.hidden]);
                (bias, Tensor::zeros([rows, self.hidden], &device))
            }
        };
        gru_gates(inputs, recurrent, state)
    }
}

/// Three linear maps' weights and biases side by side (a missing bias as zeros).
fn side_by_side(linears: [&Linear; 3]) -> (Tensor<2>, Tensor<1>) {
    let weights = Tensor::cat(linears.iter().map(|linear| linear.weight.val()).collect(), 1);
    let biases = linears.iter().map(|linear| bias_of(linear)).collect();
    (weights, Tensor::cat(biases, 0))
}

#[cfg(test)]
mod tests {
    use burn::nn::GruConfig;
    use burn::tensor::{Distribution, Gradients};

    use super::*;
    use crate::tensor::device::training_device;
    use crate::tensor::fused::testing::assert_close;

    fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
        tensor.into_data().try_to_vec::<f32>().expect("f32")
    }

    /// Three steps from a given state, the inputs of all three from one product, against
    /// burn-nn's `Gru` stepped three times: the states and every gradient agree.
    #[test]
    fn a_sequence_from_one_input_product_is_burns_gru_stepped() {
        let device = training_device();
        let (rows, d_in, hidden, steps) = (5, 6, 4, 3);
        let gru = GruConfig::new(d_in, hidden, true).with_reset_after(true).init(&device);
        let x = Tensor::<3>::random([steps, rows, d_in], Distribution::Normal(0.0, 1.0), &device).require_grad();
        let h0 = Tensor::<2>::random([rows, hidden], Distribution::Normal(0.0, 1.0), &device).require_grad();
        let weights = Tensor::<3>::random([steps, rows, hidden], Distribution::Default, &device);
        let burn_states: Vec<Tensor<2>> = (0..steps)
            .scan(h0.clone(), |h, t| {
                let x_t = x.clone().narrow(0, t, 1).reshape([rows, 1, d_in]);
                *h = gru.forward(x_t, Some(h.clone())).reshape([rows, hidden]);
                Some(h.clone())
            })
            .collect();
        let layer = GruLayer::new(&gru);
        let inputs = layer.inputs(x.clone().reshape([steps * rows, d_in])).reshape([steps, rows, 3 * hidden]);
        let fused_states: Vec<Tensor<2>> = (0..steps)
            .scan(h0.clone(), |h, t| {
                *h = layer.step_from(inputs.clone().narrow(0, t, 1).reshape([rows, 3 * hidden]), Some(h.clone()));
                Some(h.clone())
            })
            .collect();
        let objective = |states: Vec<Tensor<2>>| (Tensor::stack::<3>(states, 0) * weights.clone()).sum();
        let (burn_loss, fused_loss) = (objective(burn_states), objective(fused_states));
        assert_close("loss", &values(burn_loss.clone()), &values(fused_loss.clone()));
        let (burn_grads, fused_grads) = (burn_loss.backward(), fused_loss.backward());
        let grad = |tensor: Tensor<2>, grads: &Gradients| values(tensor.grad(grads).expect("a gradient"));
        assert_close("d h0", &grad(h0.clone(), &burn_grads), &grad(h0.clone(), &fused_grads));
        let dx = |grads: &Gradients| values(x.grad(grads).expect("a gradient"));
        assert_close("d x", &dx(&burn_grads), &dx(&fused_grads));
        for (gate, controller) in [("r", &gru.reset_gate), ("z", &gru.update_gate), ("n", &gru.new_gate)] {
            for (side, linear) in [("input", &controller.input_transform), ("hidden", &controller.hidden_transform)] {
                let name = format!("gate {gate} {side}");
                assert_close(&name, &grad(linear.weight.val(), &burn_grads), &grad(linear.weight.val(), &fused_grads));
                let bias = linear.bias.as_ref().expect("bias").val();
                let bias_grad = |grads: &Gradients| values(bias.grad(grads).expect("a gradient"));
                assert_close(&format!("{name} bias"), &bias_grad(&burn_grads), &bias_grad(&fused_grads));
            }
        }
    }

    /// From no state, the step is burn-nn's from zeros.
    #[test]
    fn a_step_from_no_state_starts_from_zeros() {
        let device = training_device();
        let gru = GruConfig::new(3, 4, true).with_reset_after(true).init(&device);
        let x = Tensor::<2>::random([2, 3], Distribution::Normal(0.0, 1.0), &device);
        let want = gru.forward(x.clone().reshape([2, 1, 3]), None).reshape([2, 4]);
        assert_close("h'", &values(want), &values(GruLayer::new(&gru).step(x, None)));
    }
}
