//! Fused CPU kernels for inference: the stacked GRU of GRU-CG / GRU-HG (Section IV-D), one pass per layer.
//! Used where no gradient is needed on burn-flex (evaluation, serving); training keeps burn's differentiable ops.
//!
//! burn-flex runs a GRU layer as six matrix products and a dozen element-wise ops,
//! each a pass over memory, with scalar libm `exp` and `tanh`. Here a layer is two
//! products (the three gates' weights side by side, through `gemm`, the crate
//! burn-flex itself multiplies with) and one loop that applies the gates with
//! `wide`'s SIMD `exp` and `tanh`. A state may hold fewer rows than the input: input
//! row r reads state row r mod rows. That is how the K samples of a rollout share the
//! state of its first relational step (computed once on the batch's rows) without
//! copying it, and its hidden products are computed once, not K times.

use burn::nn::{Gru, Linear};
use burn::tensor::Tensor;

/// A [`StackedGru`](super::nn::StackedGru)'s weights, copied to the host for [`HostGru::step`].
#[derive(Debug, Clone)]
pub struct HostGru {
    layers: Vec<Layer>,
    head: Dense,
}

/// The state of a [`HostGru`] after a step: one `[rows, hidden]` buffer per layer.
#[derive(Debug, Clone, PartialEq)]
pub struct HostGruState {
    rows: usize,
    layers: Vec<Vec<f32>>,
}

impl HostGruState {
    /// Rows of the state (a divisor of the next step's input rows).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Layer `layer`'s hidden state, `[rows, hidden]` row-major.
    pub fn layer(&self, layer: usize) -> &[f32] {
        &self.layers[layer]
    }
}

/// `y = x W + b` with `W` `[d_in, d_out]` row-major, as burn's `Linear` stores it.
#[derive(Debug, Clone)]
struct Dense {
    d_in: usize,
    d_out: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

/// One GRU layer (`reset_after`, PyTorch's form); gate columns ordered r | z | n.
#[derive(Debug, Clone)]
struct Layer {
    hidden: usize,
    /// W_i, b_i: `[d_in, 3 hidden]`.
    input: Dense,
    /// W_h, b_h: `[hidden, 3 hidden]`.
    recurrent: Dense,
    /// burn's optional clamp of the new state.
    clip: Option<f32>,
}

/// Why a GRU cannot run on the host kernel.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HostGruError {
    /// The kernel implements burn's `reset_after = true` form only.
    #[error("GRU layer {0}: only reset_after = true (PyTorch's form) has a host kernel")]
    ResetBefore(usize),
    /// A parameter's values could not be read as f32.
    #[error("GRU parameters are not f32: {0}")]
    Dtype(String),
}

impl HostGru {
    /// Copies the weights of `layers` (input first) and `head` to the host.
    pub fn new(layers: &[Gru], head: &Linear) -> Result<Self, HostGruError> {
        let layers = layers
            .iter()
            .enumerate()
            .map(|(index, gru)| {
                if !gru.reset_after {
                    return Err(HostGruError::ResetBefore(index));
                }
                let gates = [&gru.reset_gate, &gru.update_gate, &gru.new_gate];
                let input = Dense::side_by_side(&gates.map(|gate| &gate.input_transform))?;
                let recurrent = Dense::side_by_side(&gates.map(|gate| &gate.hidden_transform))?;
                Ok(Layer { hidden: gru.d_hidden, input, recurrent, clip: gru.clip.map(|clip| clip as f32) })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { layers, head: Dense::side_by_side(&[head])? })
    }

    /// Input features of the first layer.
    pub fn d_input(&self) -> usize {
        self.layers.first().map_or(self.head.d_in, |layer| layer.input.d_in)
    }

    /// Outputs of the head.
    pub fn d_output(&self) -> usize {
        self.head.d_out
    }

    /// One step, as [`StackedGru::step`](super::nn::StackedGru::step): feeds `x`
    /// (`[rows, d_input]` row-major) through the layers from `state` (zeros when
    /// `None`) and returns the head's outputs (`[rows, d_output]`) and the new state.
    ///
    /// # Panics
    /// If `x`'s length is not `rows * d_input`, or the state's rows do not divide `rows`.
    pub fn step(&self, x: &[f32], rows: usize, state: Option<&HostGruState>) -> (Vec<f32>, HostGruState) {
        assert_eq!(x.len(), rows * self.d_input(), "input of {} values for {rows} rows", x.len());
        if let Some(state) = state {
            assert!(0 < state.rows && rows.is_multiple_of(state.rows), "{rows} rows on a state of {}", state.rows);
        }
        let mut gates_in = Vec::new();
        let mut gates_rec = Vec::new();
        let mut next = Vec::with_capacity(self.layers.len());
        for (index, layer) in self.layers.iter().enumerate() {
            let input = next.last().map_or(x, |h: &Vec<f32>| h.as_slice());
            layer.input.apply(input, rows, &mut gates_in); // [rows, 3h]
            let previous = state.map(|state| (state.layers[index].as_slice(), state.rows));
            if let Some((h, state_rows)) = previous {
                layer.recurrent.apply(h, state_rows, &mut gates_rec); // [state rows, 3h]
            }
            let mut h_new = vec![0.0f32; rows * layer.hidden];
            layer.gates(&gates_in, previous.map(|(h, state_rows)| (h, gates_rec.as_slice(), state_rows)), &mut h_new);
            next.push(h_new);
        }
        let top = next.last().map_or(x, |h| h.as_slice());
        let mut out = Vec::new();
        self.head.apply(top, rows, &mut out);
        (out, HostGruState { rows, layers: next })
    }
}

impl Dense {
    /// The `Linear`s' weights side by side (columns of the first, then the second, ...);
    /// a missing bias is zeros.
    fn side_by_side(linears: &[&Linear]) -> Result<Self, HostGruError> {
        let host = |tensor: Tensor<2>| {
            tensor.into_data().try_to_vec::<f32>().map_err(|e| HostGruError::Dtype(format!("{e:?}")))
        };
        let [d_in, _] = linears[0].weight.dims();
        let widths: Vec<usize> = linears.iter().map(|linear| linear.weight.dims()[1]).collect();
        let d_out = widths.iter().sum();
        let mut weight = vec![0.0f32; d_in * d_out];
        let mut bias = vec![0.0f32; d_out];
        let mut column = 0;
        for (linear, &width) in linears.iter().zip(&widths) {
            assert_eq!(linear.weight.dims()[0], d_in, "side-by-side layers read the same input");
            let values = host(linear.weight.val())?;
            for row in 0..d_in {
                weight[row * d_out + column..row * d_out + column + width]
                    .copy_from_slice(&values[row * width..(row + 1) * width]);
            }
            if let Some(b) = &linear.bias {
                let values = host(b.val().unsqueeze::<2>())?;
                bias[column..column + width].copy_from_slice(&values);
            }
            column += width;
        }
        Ok(Self { d_in, d_out, weight, bias })
    }

    /// `out = x W + b` for `rows` rows of `x` (`out` is resized).
    fn apply(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        assert_eq!(x.len(), rows * self.d_in, "input of {} values for [{rows}, {}]", x.len(), self.d_in);
        out.clear();
        out.reserve(rows * self.d_out);
        for _ in 0..rows {
            out.extend_from_slice(&self.bias);
        }
        matmul_accumulate(x, &self.weight, out, rows, self.d_in, self.d_out);
    }
}

impl Layer {
    /// h' = (1 - z) n + z h with r = sigmoid(i_r + h_r), z = sigmoid(i_z + h_z),
    /// n = tanh(i_n + r h_n) (burn's `reset_after` GRU, PyTorch's equations), where i
    /// and h are the input and recurrent products with their biases. Without a
    /// previous state, h = 0 and its products are the recurrent biases.
    ///
    /// `previous`: the state, its products `[state rows, 3h]` and its rows; row r of
    /// the output reads row r mod state rows of both.
    fn gates(&self, gates_in: &[f32], previous: Option<(&[f32], &[f32], usize)>, out: &mut [f32]) {
        let zeros = vec![0.0f32; self.hidden];
        let previous = previous.unwrap_or((&zeros, &self.recurrent.bias, 1));
        let rows = Rows { hidden: self.hidden, gates_in, previous, clip: self.clip.unwrap_or(f32::INFINITY) };
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: this CPU has AVX-512F (checked on the line above).
                return unsafe { rows.apply_avx512(out) };
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: this CPU has AVX2 and FMA (checked on the line above).
                return unsafe { rows.apply_avx2(out) };
            }
        }
        rows.apply(out);
    }
}

/// The inputs of [`Layer::gates`] for all rows.
struct Rows<'a> {
    hidden: usize,
    gates_in: &'a [f32],
    /// Previous state, its recurrent products and its rows.
    previous: (&'a [f32], &'a [f32], usize),
    /// The clamp of the new state (infinity: none).
    clip: f32,
}

impl Rows<'_> {
    /// The gate loop compiled for AVX-512 (the loop body vectorises to 16 lanes).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn apply_avx512(&self, out: &mut [f32]) {
        self.apply(out);
    }

    /// The gate loop compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn apply_avx2(&self, out: &mut [f32]) {
        self.apply(out);
    }

    /// Writes every row of `out` (`[rows, hidden]`). Plain loops over equal-length
    /// slices, inlined into the `target_feature` copies above so they vectorise there.
    #[inline(always)]
    fn apply(&self, out: &mut [f32]) {
        let h = self.hidden;
        let (state, products, state_rows) = self.previous;
        for (row, h_new) in out.chunks_exact_mut(h).enumerate() {
            let gi = &self.gates_in[row * 3 * h..(row + 1) * 3 * h];
            let s = row % state_rows;
            let gh = &products[s * 3 * h..(s + 1) * 3 * h];
            let h_prev = &state[s * h..(s + 1) * h];
            let (i_r, i_z, i_n) = (&gi[..h], &gi[h..2 * h], &gi[2 * h..]);
            let (h_r, h_z, h_n) = (&gh[..h], &gh[h..2 * h], &gh[2 * h..]);
            for u in 0..h {
                let r = sigmoid(i_r[u] + h_r[u]);
                let z = sigmoid(i_z[u] + h_z[u]);
                let n = tanh(i_n[u] + r * h_n[u]);
                h_new[u] = ((1.0 - z) * n + z * h_prev[u]).clamp(-self.clip, self.clip);
            }
        }
    }
}

/// e^x to about 1e-7 relative error (Cephes' `expf`: x = n ln 2 + r, a degree-6
/// polynomial in r, 2^n from the exponent bits), written branch-free so a loop of
/// it vectorises; x is clamped to [-87, 88], so e^x stays a normal, finite f32.
#[inline(always)]
fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = x - n * 0.693_359_4 + n * 2.121_944_4e-4;
    let p = 1.987_569_1e-4;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    // 2^n: n + 127 lands in the low mantissa bits of n + (127 + 2^23), and shifting
    // those into the exponent field builds the power exactly (an `as` cast would
    // saturate lane by lane and keep the loop from vectorising).
    let biased = (n + (127.0 + 8_388_608.0)).to_bits();
    e * f32::from_bits(biased << 23)
}

/// The logistic function 1 / (1 + e^-x).
#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// tanh x = 1 - 2 / (e^2x + 1) (absolute error about 1e-7).
#[inline(always)]
fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// `out += a b` for row-major `a` `[m, k]`, `b` `[k, n]`, `out` `[m, n]`, on this thread.
///
/// # Panics
/// If a slice's length does not match its shape.
pub fn matmul_accumulate(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize) {
    assert_eq!(a.len(), m * k, "lhs of {} values for [{m}, {k}]", a.len());
    assert_eq!(b.len(), k * n, "rhs of {} values for [{k}, {n}]", b.len());
    assert_eq!(out.len(), m * n, "output of {} values for [{m}, {n}]", out.len());
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let (k_i, n_i) = (k as isize, n as isize);
    // SAFETY: the three slices hold exactly [m, k], [k, n] and [m, n] row-major
    // elements (checked above), so every index gemm forms from these strides is in
    // bounds; `out` is borrowed mutably and does not alias `a` or `b`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n_i,
            true,
            a.as_ptr(),
            1,
            k_i,
            b.as_ptr(),
            1,
            n_i,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution, TensorData};

    use super::*;
    use crate::predict::nn::StackedGru;

    fn values(tensor: Tensor<2>) -> Vec<f32> {
        tensor.into_data().try_to_vec::<f32>().expect("f32")
    }

    #[test]
    fn the_activations_match_libm() {
        let mut worst = (0.0f32, 0.0f32, 0.0f32);
        for step in -4000..=4000 {
            let x = step as f32 * 0.025; // -100 ..= 100
            let relative = |got: f32, want: f32| (got - want).abs() / want.abs().max(f32::MIN_POSITIVE);
            if (-87.0..=88.0).contains(&x) {
                worst.0 = worst.0.max(relative(exp(x), x.exp()));
            }
            worst.1 = worst.1.max((sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs());
            worst.2 = worst.2.max((tanh(x) - x.tanh()).abs());
        }
        assert!(worst.0 < 3e-7 && worst.1 < 1e-7 && worst.2 < 3e-7, "exp, sigmoid, tanh errors {worst:?}");
        assert!(exp(f32::NAN).is_nan() && sigmoid(f32::NAN).is_nan() && tanh(f32::NAN).is_nan());
        assert_eq!((sigmoid(1e30), tanh(1e30), tanh(-1e30)), (1.0, 1.0, -1.0));
        assert!((0.0..1e-37).contains(&sigmoid(-1e30)));
    }

    #[test]
    fn matmul_accumulate_adds_the_product() {
        let a = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]; // [2, 3]
        let b = [1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0]; // [3, 2]
        let mut out = vec![10.0f32, 20.0, 30.0, 40.0];
        matmul_accumulate(&a, &b, &mut out, 2, 3, 2);
        assert_eq!(out, [14.0, 25.0, 40.0, 51.0]);
    }

    #[test]
    fn the_host_gru_steps_as_burns_gru_does() {
        let device = Device::flex();
        device.seed(7);
        let gru = StackedGru::new(3, 16 + 3, 3, 2, &device); // 19 units: SIMD lanes and a scalar tail
        let host = HostGru::new(&gru.layers, &gru.head).expect("reset_after GRU");
        let (batch, k) = (5, 4);
        let close = |a: &[f32], b: &[f32], what: &str| {
            assert_eq!(a.len(), b.len(), "{what}");
            for (index, (x, y)) in a.iter().zip(b).enumerate() {
                assert!((x - y).abs() < 1e-5, "{what}[{index}]: host {x}, burn {y}");
            }
        };
        // Step 0 from zeros on the batch's rows.
        let x0 = Tensor::<2>::random([batch, 3], Distribution::Normal(0.0, 2.0), &device);
        let (want0, state0) = gru.step(x0.clone(), None);
        let (got0, host0) = host.step(&values(x0), batch, None);
        close(&got0, &values(want0), "step 0 outputs");
        for (layer, tensor) in state0.iter().enumerate() {
            close(host0.layer(layer), &values(tensor.clone()), "step 0 state");
        }
        // Step 1 on K copies: the host reads the shared state by row modulo, burn a repeated one.
        let x1 = Tensor::<2>::random([k * batch, 3], Distribution::Normal(0.0, 2.0), &device);
        let repeated: Vec<Tensor<2>> = state0.into_iter().map(|s| s.repeat_dim(0, k)).collect();
        let (want1, state1) = gru.step(x1.clone(), Some(repeated));
        let (got1, host1) = host.step(&values(x1.clone()), k * batch, Some(&host0));
        close(&got1, &values(want1), "step 1 outputs");
        assert_eq!(host1.rows(), k * batch);
        // Step 2 from the full state.
        let (want2, _) = gru.step(x1.clone(), Some(state1));
        let (got2, _) = host.step(&values(x1), k * batch, Some(&host1));
        close(&got2, &values(want2), "step 2 outputs");
    }

    #[test]
    fn extreme_inputs_saturate_the_gates_without_nan() {
        let device = Device::flex();
        device.seed(3);
        let gru = StackedGru::new(2, 8, 2, 1, &device);
        let host = HostGru::new(&gru.layers, &gru.head).expect("reset_after GRU");
        let x = vec![1e4f32, -1e4, -1e4, 1e4, 0.0, 0.0];
        let (out, state) = host.step(&x, 3, None);
        let (want, _) = gru.step(Tensor::<2>::from_data(TensorData::new(x, [3, 2]), &device), None);
        assert!(out.iter().chain(state.layer(0)).all(|v| v.is_finite()));
        for (a, b) in out.iter().zip(values(want)) {
            assert!((a - b).abs() < 1e-4, "host {a}, burn {b}");
        }
    }
}
