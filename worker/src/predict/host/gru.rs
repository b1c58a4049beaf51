//! The stacked GRU of GRU-CG / GRU-HG (Section IV-D) on host buffers: per layer two products and one gate loop.
//! The K samples of a rollout share the first relational step's state, read by row modulo.
//!
//! A state may hold fewer rows than the input: input row r reads state row r mod
//! rows. That is how the K samples of a rollout share the state of its first
//! relational step (computed once on the batch's rows) without copying it, and its
//! hidden products are computed once, not K times; a zero state skips its product.

use burn::nn::{Gru, Linear};

use super::HostError;
use crate::tensor::kernels::activation::{Kernel, sigmoid, tanh, vectorised};
use crate::tensor::kernels::dense::Dense;

/// A [`StackedGru`](crate::predict::nn::StackedGru)'s weights, copied to the host for [`HostGru::step`].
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

impl HostGru {
    /// Copies the weights of `layers` (input first) and `head` to the host.
    pub fn new(layers: &[Gru], head: &Linear) -> Result<Self, HostError> {
        let layers = layers
            .iter()
            .enumerate()
            .map(|(index, gru)| {
                if !gru.reset_after {
                    return Err(HostError::ResetBefore(index));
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

    /// One step, as [`StackedGru::step`](crate::predict::nn::StackedGru::step): feeds `x`
    /// (`[rows, d_input]` row-major) through the layers from `state` (zeros when
    /// `None`) and returns the head's outputs (`[rows, d_output]`) and the new state.
    ///
    /// Rows go through every layer and the head in blocks of [`BLOCK_ROWS`], so the
    /// gate pre-activations stay in cache between their products and the gate loop.
    ///
    /// # Panics
    /// If `x`'s length is not `rows * d_input`, or the state's rows do not divide `rows`.
    pub fn step(&self, x: &[f32], rows: usize, state: Option<&HostGruState>) -> (Vec<f32>, HostGruState) {
        assert_eq!(x.len(), rows * self.d_input(), "input of {} values for {rows} rows", x.len());
        if let Some(state) = state {
            // Copies of the state's rows, or the same rows (none at all for a scene without edges).
            let copies = state.rows == rows || (0 < state.rows && rows.is_multiple_of(state.rows));
            assert!(copies, "{rows} rows on a state of {}", state.rows);
        }
        // A state shared by copies of its rows: its recurrent products once, on its own rows.
        let shared: Vec<Option<Vec<f32>>> = self
            .layers
            .iter()
            .enumerate()
            .map(|(index, layer)| {
                let state = state.filter(|state| state.rows < rows)?;
                let mut products = Vec::new();
                layer.recurrent.product(&state.layers[index], state.rows, &mut products);
                Some(products)
            })
            .collect();
        let mut next: Vec<Vec<f32>> = self.layers.iter().map(|layer| vec![0.0f32; rows * layer.hidden]).collect();
        let mut out = vec![0.0f32; rows * self.head.d_out];
        let (mut gates_in, mut gates_rec, mut head) = (Vec::new(), Vec::new(), Vec::new());
        for first in (0..rows).step_by(BLOCK_ROWS) {
            let block = (rows - first).min(BLOCK_ROWS);
            for (index, layer) in self.layers.iter().enumerate() {
                let (below, rest) = next.split_at_mut(index);
                let input = match below.last() {
                    Some(h) => &h[first * layer.input.d_in..(first + block) * layer.input.d_in],
                    None => &x[first * layer.input.d_in..(first + block) * layer.input.d_in],
                };
                layer.input.product(input, block, &mut gates_in); // [block, 3h], biases added by `gates`
                let h = layer.hidden;
                let previous = match (state, &shared[index]) {
                    (None, _) => Previous::Zero,
                    (Some(state), Some(products)) => {
                        Previous::Shared { state: &state.layers[index], products, rows: state.rows, first }
                    }
                    (Some(state), None) => {
                        let h_prev = &state.layers[index][first * h..(first + block) * h];
                        layer.recurrent.product(h_prev, block, &mut gates_rec); // [block, 3h]
                        Previous::Rows { state: h_prev, products: &gates_rec }
                    }
                };
                layer.gates(&gates_in, previous, &mut rest[0][first * h..(first + block) * h]);
            }
            let top = match next.last() {
                Some(h) => &h[first * self.head.d_in..(first + block) * self.head.d_in],
                None => &x[first * self.head.d_in..(first + block) * self.head.d_in],
            };
            self.head.apply(top, block, &mut head);
            out[first * self.head.d_out..(first + block) * self.head.d_out].copy_from_slice(&head);
        }
        (out, HostGruState { rows, layers: next })
    }
}

/// Rows per block of [`HostGru::step`]: a block's gate pre-activations (`[256, 3h]`,
/// 384 KiB at h = 128) stay in L2 between the products and the gate loop.
pub const BLOCK_ROWS: usize = 256;

/// The previous state of a block of rows, as [`Layer::gates`] reads it.
#[derive(Clone, Copy)]
enum Previous<'a> {
    /// No state: h = 0, whose products are the recurrent biases.
    Zero,
    /// The block's own rows of the state and their products `[block, 3h]`.
    Rows { state: &'a [f32], products: &'a [f32] },
    /// A state of `rows` rows read by modulo from the block's first global row, with
    /// its products `[rows, 3h]`.
    Shared { state: &'a [f32], products: &'a [f32], rows: usize, first: usize },
}

impl Layer {
    /// h' = (1 - z) n + z h with r = sigmoid(i_r + h_r), z = sigmoid(i_z + h_z),
    /// n = tanh(i_n + r h_n) (burn's `reset_after` GRU, PyTorch's equations), where i
    /// and h are the input and recurrent products; their biases are added here.
    fn gates(&self, gates_in: &[f32], previous: Previous<'_>, out: &mut [f32]) {
        let h = self.hidden;
        let zeros;
        // (state, products, state rows, first global row): row r reads (first + r) mod state rows.
        let previous = match previous {
            Previous::Zero => {
                zeros = vec![0.0f32; 3 * h];
                (&zeros[..h], zeros.as_slice(), 1, 0)
            }
            Previous::Rows { state, products } => (state, products, out.len() / h, 0),
            Previous::Shared { state, products, rows, first } => (state, products, rows, first),
        };
        let rows = Rows {
            hidden: h,
            gates_in,
            bias_in: &self.input.bias,
            bias_rec: &self.recurrent.bias,
            previous,
            clip: self.clip.unwrap_or(f32::INFINITY),
        };
        vectorised(GateLoop { rows: &rows, out });
    }
}

/// [`Rows::apply`] as a [`Kernel`], so it is compiled for the CPU's vector unit.
struct GateLoop<'a, 'b> {
    rows: &'a Rows<'b>,
    out: &'a mut [f32],
}

impl Kernel for GateLoop<'_, '_> {
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        self.rows.apply::<FMA>(self.out);
    }
}

/// The inputs of [`Layer::gates`] for all rows.
struct Rows<'a> {
    hidden: usize,
    /// Input products without bias, `[rows, 3h]`.
    gates_in: &'a [f32],
    /// b_i and b_h, `[3h]` each.
    bias_in: &'a [f32],
    bias_rec: &'a [f32],
    /// Previous state, its recurrent products, its rows and the first global row.
    previous: (&'a [f32], &'a [f32], usize, usize),
    /// The clamp of the new state (infinity: none).
    clip: f32,
}

impl Rows<'_> {
    /// Writes every row of `out` (`[rows, hidden]`). Plain loops over equal-length
    /// slices, inlined into [`vectorised`]'s copies so they vectorise there; `FMA`
    /// fuses the activations' multiply-adds (only where `fma` is enabled).
    #[inline(always)]
    fn apply<const FMA: bool>(&self, out: &mut [f32]) {
        let h = self.hidden;
        let (state, products, state_rows, first) = self.previous;
        let (b_ir, b_iz, b_in) = (&self.bias_in[..h], &self.bias_in[h..2 * h], &self.bias_in[2 * h..3 * h]);
        let (b_hr, b_hz, b_hn) = (&self.bias_rec[..h], &self.bias_rec[h..2 * h], &self.bias_rec[2 * h..3 * h]);
        for (row, h_new) in out.chunks_exact_mut(h).enumerate() {
            let gi = &self.gates_in[row * 3 * h..(row + 1) * 3 * h];
            let s = (first + row) % state_rows;
            let gh = &products[s * 3 * h..(s + 1) * 3 * h];
            let h_prev = &state[s * h..(s + 1) * h];
            let (i_r, i_z, i_n) = (&gi[..h], &gi[h..2 * h], &gi[2 * h..]);
            let (h_r, h_z, h_n) = (&gh[..h], &gh[h..2 * h], &gh[2 * h..]);
            for u in 0..h {
                let r = sigmoid::<FMA>(i_r[u] + b_ir[u] + h_r[u] + b_hr[u]);
                let z = sigmoid::<FMA>(i_z[u] + b_iz[u] + h_z[u] + b_hz[u]);
                let n = tanh::<FMA>(i_n[u] + b_in[u] + r * (h_n[u] + b_hn[u]));
                h_new[u] = ((1.0 - z) * n + z * h_prev[u]).clamp(-self.clip, self.clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution, Tensor, TensorData};

    use super::*;
    use crate::predict::nn::StackedGru;

    fn values(tensor: Tensor<2>) -> Vec<f32> {
        tensor.into_data().try_to_vec::<f32>().expect("f32")
    }

    #[test]
    fn the_host_gru_steps_as_burns_gru_does() {
        let device = Device::flex();
        device.seed(7);
        let gru = StackedGru::new(3, 16 + 3, 3, 2, &device); // 19 units: SIMD lanes and a scalar tail
        let host = HostGru::new(&gru.layers, &gru.head).expect("reset_after GRU");
        let (batch, k) = (97, 4); // 388 rows: two blocks, the shared state read across their boundary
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
    fn the_portable_gate_loop_agrees_with_the_vectorised_one() {
        let (h, rows) = (21, 6);
        let wave =
            |len: usize, scale: f32| -> Vec<f32> { (0..len).map(|i| ((i * 7919) % 23) as f32 * scale - 1.0).collect() };
        let (gates_in, products, state) = (wave(rows * 3 * h, 0.2), wave(3 * 3 * h, 0.15), wave(3 * h, 0.1));
        let (bias_in, bias_rec) = (wave(3 * h, 0.05), wave(3 * h, 0.07));
        let rows_in = Rows {
            hidden: h,
            gates_in: &gates_in,
            bias_in: &bias_in,
            bias_rec: &bias_rec,
            previous: (&state, &products, 3, 1),
            clip: 0.9,
        };
        let mut portable = vec![0.0f32; rows * h];
        rows_in.apply::<false>(&mut portable);
        let layer = Layer {
            hidden: h,
            input: Dense { d_in: 1, d_out: 3 * h, weight: vec![0.0; 3 * h], bias: bias_in.clone() },
            recurrent: Dense { d_in: h, d_out: 3 * h, weight: vec![0.0; 3 * h * h], bias: bias_rec.clone() },
            clip: Some(0.9),
        };
        let mut dispatched = vec![0.0f32; rows * h];
        layer.gates(
            &gates_in,
            Previous::Shared { state: &state, products: &products, rows: 3, first: 1 },
            &mut dispatched,
        );
        for (a, b) in portable.iter().zip(&dispatched) {
            assert!((a - b).abs() < 1e-6 && a.abs() <= 0.9, "portable {a}, dispatched {b}");
        }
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
