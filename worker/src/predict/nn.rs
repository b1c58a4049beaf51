//! Building blocks of the predictor: the 3-layer MLPs, the pair MLP with a split first layer,
//! Gumbel-softmax (Section IV "Inferring relation patterns") and the stacked GRU of the evolution.
//!
//! Tensors live on whatever [`Device`] their inputs are on, so the code runs on any
//! burn backend; the evolution steps its GRU on fused gates ([`FusedGru`], a flex
//! extension) on flex and on burn-nn's GRU elsewhere.
//! Gumbel noise is drawn on the host from a seeded `ChaCha8Rng` and uploaded, so a
//! run is reproducible from its seed.

use burn::module::Module;
use burn::nn::{Gru, GruConfig, Linear, LinearConfig};
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::host::{HostGru, HostGruState};
use crate::tensor::fused::{self, GruLayer, bias_of, dense, on_rows, product};
use crate::tensor::to_host;

/// eps of the Gumbel noise g = -log(eps - log(U + eps)) (NRI lineage, NOTES.md section 1).
pub const GUMBEL_EPS: f64 = 1e-10;

/// A multi-layer perceptron with ReLU between layers and a linear last layer.
///
/// Should be created with [`Mlp::new`].
#[derive(Module, Debug)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// An MLP `d_input -> hidden -> ... -> d_output` with `n_layers` linear layers.
    ///
    /// # Panics
    /// If `n_layers` is 0.
    pub fn new(d_input: usize, hidden: usize, d_output: usize, n_layers: usize, device: &Device) -> Self {
        assert!(0 < n_layers, "an MLP needs at least one layer");
        let layers = (0..n_layers)
            .map(|layer| {
                let d_in = if layer == 0 { d_input } else { hidden };
                let d_out = if layer + 1 == n_layers { d_output } else { hidden };
                LinearConfig::new(d_in, d_out).init(device)
            })
            .collect();
        Self { layers }
    }

    /// Applies the MLP to the last axis.
    ///
    /// # Shapes
    /// - `x`: `[..., d_input]` -> `[..., d_output]`
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |x, (i, layer)| match i == last {
            true => dense(layer, x),
            false => relu(dense(layer, x)),
        })
    }
}

/// An MLP on the concatenation `[a_i, b_j]` of two per-node features, for every
/// pair (i, j), whose first layer is split: `W [a_i, b_j] = W_a a_i + W_b b_j`. The
/// two products are computed once per node and broadcast-added over the pairs,
/// which costs `O(N H^2)` instead of `O(N^2 H^2)` for that layer.
///
/// Should be created with [`PairMlp::new`].
#[derive(Module, Debug)]
pub struct PairMlp {
    /// First-layer weights on the receiver's features `a_i`, with the layer's bias.
    pub left: Linear,
    /// First-layer weights on the sender's features `b_j`, without bias.
    pub right: Linear,
    /// The remaining layers, applied after a ReLU.
    pub rest: Mlp,
}

impl PairMlp {
    /// A pair MLP with `n_layers >= 2` layers: `2 d_node -> hidden -> ... -> d_output`.
    ///
    /// # Panics
    /// If `n_layers < 2`.
    pub fn new(d_node: usize, hidden: usize, d_output: usize, n_layers: usize, device: &Device) -> Self {
        assert!(2 <= n_layers, "a pair MLP needs at least two layers");
        Self {
            left: LinearConfig::new(d_node, hidden).init(device),
            right: LinearConfig::new(d_node, hidden).with_bias(false).init(device),
            rest: Mlp::new(hidden, hidden, d_output, n_layers - 1, device),
        }
    }

    /// The MLP on `[s_ij a_i, r_ij b_j]` for all pairs, with optional per-pair scales
    /// of the two halves (eq. graph_attention scales them by the attention shares).
    ///
    /// # Shapes
    /// - `a`, `b`: `[batch, n, d_node]`
    /// - `left_scale`, `right_scale`: `[batch, n, n]` (i, j)
    /// - output: `[batch, n, n, d_output]`, index `[b, i, j]`
    pub fn forward(
        &self,
        a: Tensor<3>,
        b: Tensor<3>,
        left_scale: Option<Tensor<3>>,
        right_scale: Option<Tensor<3>>,
    ) -> Tensor<4> {
        let [batch, n, _] = a.dims();
        let bias = self.left.bias.as_ref().map(|bias| bias.val());
        // W_a a_i without bias, then the bias once per pair.
        let pa = on_rows(a, |rows| product(rows, self.left.weight.val())).unsqueeze_dim::<4>(2); // [batch, n, 1, hidden]
        let pb = dense(&self.right, b).unsqueeze_dim::<4>(1); // [batch, 1, n, hidden]
        let pa = match left_scale {
            Some(scale) => pa * scale.unsqueeze_dim::<4>(3), // [batch, n, n, hidden]
            None => pa,
        };
        let pb = match right_scale {
            Some(scale) => pb * scale.unsqueeze_dim::<4>(3), // [batch, n, n, hidden]
            None => pb,
        };
        let mut pre = pa + pb; // [batch, n, n, hidden]
        if let Some(bias) = bias {
            pre = pre + bias.unsqueeze::<4>();
        }
        let hidden = self.left.weight.dims()[1];
        let pre = pre.expand([batch, n, n, hidden]); // [batch, n, n, hidden]
        self.rest.forward(relu(pre))
    }

    /// [`PairMlp::forward`] at `pairs` only: `[P, d_output]`, row p the MLP on pair p
    /// with its scales (`[P]` each), the same values as the dense form there.
    pub fn forward_at(
        &self,
        a: Tensor<3>,
        b: Tensor<3>,
        pairs: &Pairs,
        left_scale: Option<Tensor<1>>,
        right_scale: Option<Tensor<1>>,
    ) -> Tensor<2> {
        dense(self.last(), self.hidden_at(a, b, pairs, left_scale, right_scale))
    }

    /// sum_j w_ij f([s_ij a_i, r_ij b_j]) over each receiver i's pairs, `[batch, n,
    /// d_output]` (`weights` `[P]`). The last layer is linear, so this is W (sum_j w_ij
    /// u_ij) + (sum_j w_ij) b with u the last hidden activations: the last layer runs on
    /// the n receivers, not on the P pairs (the same value up to float rounding).
    pub fn weighted_sum_at(
        &self,
        a: Tensor<3>,
        b: Tensor<3>,
        pairs: &Pairs,
        scales: (Option<Tensor<1>>, Option<Tensor<1>>),
        weights: Tensor<1>,
    ) -> Tensor<3> {
        let hidden = self.hidden_at(a, b, pairs, scales.0, scales.1); // [P, hidden]
        let weights = weights.unsqueeze_dim::<2>(1); // [P, 1]
        let summed = pairs.sum_by_receiver(hidden * weights.clone()); // [batch, n, hidden]
        let total = pairs.sum_by_receiver(weights); // [batch, n, 1]
        let last = self.last();
        let product = on_rows(summed, |rows| product(rows, last.weight.val())); // [batch, n, d_output]
        product + total * bias_of(last).unsqueeze::<3>()
    }

    /// The activations before the last layer at `pairs`, `[P, hidden]`.
    fn hidden_at(
        &self,
        a: Tensor<3>,
        b: Tensor<3>,
        pairs: &Pairs,
        left_scale: Option<Tensor<1>>,
        right_scale: Option<Tensor<1>>,
    ) -> Tensor<2> {
        let [batch, n, _] = a.dims();
        let node_rows = |x: Tensor<3>| {
            let d = x.dims()[2];
            x.reshape([batch * n, d])
        };
        let pa = product(node_rows(a), self.left.weight.val()).select(0, pairs.receivers.clone()); // [P, hidden]
        let pb = dense(&self.right, node_rows(b)).select(0, pairs.senders.clone()); // [P, hidden]
        let scaled = |p: Tensor<2>, scale: Option<Tensor<1>>| match scale {
            Some(scale) => p * scale.unsqueeze_dim::<2>(1),
            None => p,
        };
        let pre = scaled(pa, left_scale) + scaled(pb, right_scale) + bias_of(&self.left).unsqueeze::<2>(); // [P, hidden]
        let inner = &self.rest.layers[..self.rest.layers.len() - 1];
        inner.iter().fold(relu(pre), |x, layer| relu(dense(layer, x)))
    }

    /// The last layer (linear, no activation after it).
    fn last(&self) -> &Linear {
        self.rest.layers.last().expect("a pair MLP has at least two layers")
    }
}

/// The real pairs of a batch (i != j, both agents real), for pair functions computed
/// only where their output is read: the dense `[batch, n, n, ..]` tensors' other
/// entries (self-loops, padding) are masked out downstream, so their values never
/// matter. Indices are row numbers: receiver b n + i, sender b n + j, pair (b n + i) n + j.
#[derive(Debug, Clone)]
pub struct Pairs {
    receivers: Tensor<1, Int>,
    senders: Tensor<1, Int>,
    flat: Tensor<1, Int>,
    reversed: Tensor<1, Int>,
    batch: usize,
    n: usize,
}

impl Pairs {
    /// The pairs where `edge_mask` (`[batch, n, n]`, 0 or 1) is 1.
    pub fn of(edge_mask: &Tensor<3>) -> Self {
        let [batch, n, _] = edge_mask.dims();
        let device = edge_mask.device();
        let flat = nonzero(&to_host(edge_mask.clone()));
        let (mut receivers, mut senders, mut reversed) = (Vec::new(), Vec::new(), Vec::new());
        for &pair in &flat {
            let (b, i, j) = (pair / (n * n), pair / n % n, pair % n);
            receivers.push(b * n + i);
            senders.push(b * n + j);
            reversed.push((b * n + j) * n + i);
        }
        let index = |indices: Vec<usize>| index_tensor(indices.into_iter(), &device);
        Self {
            receivers: index(receivers),
            senders: index(senders),
            flat: index(flat),
            reversed: index(reversed),
            batch,
            n,
        }
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.flat.dims()[0]
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `values[b, i, j]` at each pair (`[batch, n, n]` -> `[P]`); `reversed` reads `values[b, j, i]`.
    pub fn at(&self, values: Tensor<3>, reversed: bool) -> Tensor<1> {
        let index = if reversed { &self.reversed } else { &self.flat };
        values.reshape([self.batch * self.n * self.n]).select(0, index.clone())
    }

    /// `values[b, i, j, :]` at each pair: `[batch, n, n, d]` -> `[P, d]`.
    pub fn rows(&self, values: Tensor<4>) -> Tensor<2> {
        let d = values.dims()[3];
        values.reshape([self.batch * self.n * self.n, d]).select(0, self.flat.clone())
    }

    /// The pairs' rows `[P, d]` placed in zeros `[batch, n, n, d]`.
    pub fn scatter(&self, compact: Tensor<2>) -> Tensor<4> {
        let [_, d] = compact.dims();
        let (batch, n) = (self.batch, self.n);
        let dense = Tensor::zeros([batch * n * n, d], &compact.device());
        dense.select_assign(0, self.flat.clone(), compact, IndexingUpdateOp::Add).reshape([batch, n, n, d])
    }

    /// sum_j over each receiver's pairs: `[P, d]` -> `[batch, n, d]`.
    pub fn sum_by_receiver(&self, compact: Tensor<2>) -> Tensor<3> {
        let [_, d] = compact.dims();
        let (batch, n) = (self.batch, self.n);
        let sums = Tensor::zeros([batch * n, d], &compact.device());
        sums.select_assign(0, self.receivers.clone(), compact, IndexingUpdateOp::Add).reshape([batch, n, d])
    }
}

/// The positions of the non-zero entries of a 0 / 1 mask.
fn nonzero(mask: &[f32]) -> Vec<usize> {
    mask.iter().enumerate().filter(|(_, value)| **value != 0.0).map(|(index, _)| index).collect()
}

/// Row indices as an index tensor for `select` / `select_assign`.
fn index_tensor(indices: impl ExactSizeIterator<Item = usize>, device: &Device) -> Tensor<1, Int> {
    let len = indices.len();
    let values: Vec<i64> = indices.map(|index| index as i64).collect();
    Tensor::from_data(TensorData::new(values, [len]), device)
}

/// A stack of GRU layers stepped one relational step at a time, the GRU-CG / GRU-HG
/// of Section IV "Dynamic Evolution of Relations" (2 layers of 128, NOTES.md section 1).
///
/// Should be created with [`StackedGru::new`].
#[derive(Module, Debug)]
pub struct StackedGru {
    /// The layers, input first.
    pub layers: Vec<Gru>,
    /// Maps the top layer's state to relation-type logits.
    pub head: Linear,
}

impl StackedGru {
    /// `n_layers` GRUs of width `hidden` reading `d_input` features, and a linear
    /// head to `d_output` logits.
    pub fn new(d_input: usize, hidden: usize, d_output: usize, n_layers: usize, device: &Device) -> Self {
        let layers = (0..n_layers)
            .map(|layer| {
                let d_in = if layer == 0 { d_input } else { hidden };
                // reset_after = true matches PyTorch's GRU (STACK.md).
                GruConfig::new(d_in, hidden, true).with_reset_after(true).init(device)
            })
            .collect();
        Self { layers, head: LinearConfig::new(hidden, d_output).init(device) }
    }

    /// One step: feeds `x` through the layers from `state` (zeros when `None`) and
    /// returns the head's logits and the new per-layer states.
    ///
    /// # Shapes
    /// - `x`: `[rows, d_input]`
    /// - `state`: `n_layers` tensors `[rows, hidden]`
    /// - output: `([rows, d_output], n_layers x [rows, hidden])`
    pub fn step(&self, x: Tensor<2>, state: Option<Vec<Tensor<2>>>) -> (Tensor<2>, Vec<Tensor<2>>) {
        let mut input = x;
        let mut next = Vec::with_capacity(self.layers.len());
        for (layer, gru) in self.layers.iter().enumerate() {
            let previous = state.as_ref().map(|state| state[layer].clone());
            let [rows, d_in] = input.dims();
            let out = gru.forward(input.reshape([rows, 1, d_in]), previous); // [rows, 1, hidden]
            let hidden = out.dims()[2];
            let h = out.reshape([rows, hidden]); // [rows, hidden]
            next.push(h.clone());
            input = h;
        }
        (self.head.forward(input), next)
    }
}

/// A [`StackedGru`] stepped on the fused ops, a [`GruLayer`] per layer (two products
/// instead of burn-nn's six, one pass for the gates, a hand-written backward). Built
/// once per rollout, so the weights are put side by side once, not per step; the
/// same values as [`StackedGru::step`] within float rounding (tested, gradients too).
#[derive(Debug)]
pub struct FusedGru<'a> {
    gru: &'a StackedGru,
    layers: Vec<GruLayer>,
}

impl<'a> FusedGru<'a> {
    /// # Panics
    /// If a layer is not `reset_after` or clips its state ([`StackedGru::new`] builds neither).
    pub fn new(gru: &'a StackedGru) -> Self {
        Self { gru, layers: gru.layers.iter().map(GruLayer::new).collect() }
    }

    /// One step, as [`StackedGru::step`].
    pub fn step(&self, x: Tensor<2>, state: Option<Vec<Tensor<2>>>) -> (Tensor<2>, Vec<Tensor<2>>) {
        let mut input = x;
        let mut next = Vec::with_capacity(self.layers.len());
        for (layer, weights) in self.layers.iter().enumerate() {
            let previous = state.as_ref().map(|state| state[layer].clone());
            let h = weights.step(input, previous);
            next.push(h.clone());
            input = h;
        }
        (dense(&self.gru.head, input), next)
    }
}

/// A [`StackedGru`] stepped through the relational steps of one rollout, with its
/// state: on burn's ops (the differentiable [`FusedGru`] on flex), or on the
/// [`HostGru`] kernel where no gradient is needed (the same values; tests check both
/// against burn-nn's GRU).
#[derive(Debug)]
pub struct Evolution<'a> {
    engine: Engine<'a>,
    /// The head's outputs.
    d_output: usize,
}

#[derive(Debug)]
enum Engine<'a> {
    /// burn's ops: the fused gates on flex, burn-nn's GRU on any other backend.
    Tensor(Stepper<'a>, Option<Vec<Tensor<2>>>),
    Host(&'a HostGru, Option<HostGruState>),
}

/// How [`Engine::Tensor`] steps the stack.
#[derive(Debug)]
enum Stepper<'a> {
    Fused(FusedGru<'a>),
    Burn(&'a StackedGru),
}

impl<'a> Stepper<'a> {
    /// The fused gates where they run (flex, with or without autodiff), else burn-nn's GRU.
    fn new(gru: &'a StackedGru) -> Self {
        match fused::runs_on(&gru.head.weight.device()) {
            true => Self::Fused(FusedGru::new(gru)),
            false => Self::Burn(gru),
        }
    }

    fn step(&self, x: Tensor<2>, state: Option<Vec<Tensor<2>>>) -> (Tensor<2>, Vec<Tensor<2>>) {
        match self {
            Self::Fused(gru) => gru.step(x, state),
            Self::Burn(gru) => gru.step(x, state),
        }
    }
}

impl<'a> Evolution<'a> {
    /// Starts from zeros; with `host` (`gru`'s weights on the host, for tensors on
    /// burn-flex without autodiff only: it reads and writes host memory and has no
    /// gradient) the steps run on the host kernel.
    pub fn new(gru: &'a StackedGru, host: Option<&'a HostGru>) -> Self {
        let engine = match host {
            Some(kernel) => Engine::Host(kernel, None),
            None => Engine::Tensor(Stepper::new(gru), None),
        };
        Self { engine, d_output: gru.head.weight.dims()[1] }
    }

    /// One step on `x` (`[rows, d_input]`), returning the head's logits `[rows, d_output]`.
    ///
    /// `keep` (`[rows]`, 0 or 1) names the rows anything downstream reads: both
    /// engines step only those (their logits are 0 elsewhere, with no gradient) and
    /// keep their state alone, so every step of one evolution must keep the same rows
    /// of each copy.
    ///
    /// # Panics
    /// If `x` is not f32 or the kept rows do not match the state's.
    pub fn step(&mut self, x: Tensor<2>, keep: Option<Tensor<1>>) -> Tensor<2> {
        match &mut self.engine {
            Engine::Tensor(gru, state) => {
                let Some(keep) = keep else {
                    let (logits, next) = gru.step(x, state.take());
                    *state = Some(next);
                    return logits;
                };
                // Self-loops and padded pairs are never read: gather the kept rows, step
                // them, scatter their logits back into zeros.
                let [rows, _] = x.dims();
                let device = x.device();
                let kept = nonzero(&to_host(keep));
                if kept.is_empty() {
                    return Tensor::zeros([rows, self.d_output], &device);
                }
                let index = index_tensor(kept.into_iter(), &device);
                let (logits, next) = gru.step(x.select(0, index.clone()), state.take());
                *state = Some(next);
                Tensor::zeros([rows, self.d_output], &device).select_assign(0, index, logits, IndexingUpdateOp::Add)
            }
            Engine::Host(kernel, state) => {
                let [rows, d_in] = x.dims();
                let device = x.device();
                let values = to_host(x);
                let d_out = kernel.d_output();
                let logits = match keep.map(to_host) {
                    None => {
                        let (logits, next) = kernel.step(&values, rows, state.as_ref());
                        *state = Some(next);
                        logits
                    }
                    Some(keep) => {
                        let kept = nonzero(&keep);
                        let compact: Vec<f32> =
                            kept.iter().flat_map(|&row| values[row * d_in..(row + 1) * d_in].iter().copied()).collect();
                        let (compact_logits, next) = kernel.step(&compact, kept.len(), state.as_ref());
                        *state = Some(next);
                        let mut logits = vec![0.0f32; rows * d_out];
                        for (&row, values) in kept.iter().zip(compact_logits.chunks_exact(d_out)) {
                            logits[row * d_out..(row + 1) * d_out].copy_from_slice(values);
                        }
                        logits
                    }
                };
                Tensor::from_data(TensorData::new(logits, [rows, d_out]), &device)
            }
        }
    }

    /// Makes the state that of `copies` sample-major copies of its rows (row
    /// `s * rows + r` is copy s of row r): burn's state is repeated, the host
    /// kernel's is read by row modulo and stays as it is.
    pub fn share(&mut self, copies: usize) {
        if let (Engine::Tensor(_, Some(state)), true) = (&mut self.engine, 1 < copies) {
            for layer in state.iter_mut() {
                *layer = layer.clone().repeat_dim(0, copies);
            }
        }
    }
}

/// Host-side source of the run's randomness for the model (Gumbel noise, output noise).
#[derive(Debug, Clone)]
pub struct Noise {
    /// `None`: every draw is zero.
    rng: Option<ChaCha8Rng>,
}

impl Noise {
    /// Noise drawn from `rng`.
    pub fn new(rng: ChaCha8Rng) -> Self {
        Self { rng: Some(rng) }
    }

    /// No noise: every draw is zero (Gumbel-softmax becomes the plain softmax at
    /// temperature tau), for comparing computations that would draw differently.
    #[cfg(test)]
    pub fn silent() -> Self {
        Self { rng: None }
    }

    /// A new source seeded from this one's next draw (silent stays silent).
    pub fn fork(&mut self) -> Self {
        Self { rng: self.rng.as_mut().map(|rng| ChaCha8Rng::seed_from_u64(rng.next_u64())) }
    }

    /// Gumbel(0, 1) samples g = -log(eps - log(U + eps)) of `shape`.
    pub fn gumbel<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        let Some(rng) = &mut self.rng else { return Tensor::zeros(shape, device) };
        let len = shape.iter().product();
        let values: Vec<f32> = (0..len)
            .map(|_| {
                let u: f64 = rng.random();
                (-(GUMBEL_EPS - (u + GUMBEL_EPS).ln()).ln()) as f32
            })
            .collect();
        Tensor::from_data(TensorData::new(values, shape), device)
    }

    /// Standard normal samples of `shape` (Box-Muller).
    pub fn normal<const D: usize>(&mut self, shape: [usize; D], device: &Device) -> Tensor<D> {
        let Some(rng) = &mut self.rng else { return Tensor::zeros(shape, device) };
        let len = shape.iter().product();
        let values: Vec<f32> = (0..len)
            .map(|_| {
                let u1: f64 = rng.random_range(f64::EPSILON..1.0);
                let u2: f64 = rng.random();
                ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
            })
            .collect();
        Tensor::from_data(TensorData::new(values, shape), device)
    }
}

/// Gumbel-softmax over the last axis: `softmax((logits + g) / tau)`; with `hard`
/// the straight-through one-hot of its argmax (forward one-hot, gradient of the
/// soft sample). NRI lineage: soft while training, hard at evaluation.
///
/// # Shapes
/// - `logits`: `[..., classes]` -> `[..., classes]`
pub fn gumbel_softmax<const D: usize>(logits: Tensor<D>, tau: f64, hard: bool, noise: &mut Noise) -> Tensor<D> {
    let g = noise.gumbel(logits.dims(), &logits.device());
    let soft = softmax((logits + g).div_scalar(tau), D - 1);
    match hard {
        false => soft,
        true => {
            let max = soft.clone().max_dim(D - 1);
            let one_hot = soft.clone().greater_equal(max).float();
            one_hot - soft.clone().detach() + soft
        }
    }
}

/// Softmax over the last axis restricted to entries where `weights > 0`, each
/// term multiplied by its weight: `w_k exp(x_k) / sum_l w_l exp(x_l)`. With 0/1
/// weights this is a masked softmax; soft weights give the soft-membership form
/// used in eq. hypergraph_attention. Rows with no positive weight give zeros.
///
/// # Shapes
/// - `scores`, `weights`: `[..., k]` -> `[..., k]`
pub fn weighted_softmax<const D: usize>(scores: Tensor<D>, weights: Tensor<D>) -> Tensor<D> {
    let max = scores.clone().detach().max_dim(D - 1);
    let e = (scores - max).exp() * weights;
    let total = e.clone().sum_dim(D - 1).add_scalar(1e-10);
    e / total
}

#[cfg(test)]
mod tests {
    use burn::tensor::Gradients;

    use crate::tensor::fused::testing::assert_close;
    use rand::SeedableRng;

    use super::*;

    fn device() -> Device {
        Device::flex()
    }

    #[test]
    fn gumbel_softmax_samples_follow_the_softmax_of_the_logits() {
        // Hard Gumbel-max samples are exact draws from softmax(logits): check the
        // frequencies of 20,000 draws against p = softmax([0, 1, 2]).
        let mut noise = Noise::new(ChaCha8Rng::seed_from_u64(3));
        let n = 20_000;
        let logits = Tensor::<2>::from_data(TensorData::new([0.0f32, 1.0, 2.0].repeat(n), [n, 3]), &device());
        let hard = gumbel_softmax(logits.clone(), 0.5, true, &mut noise);
        let counts: Vec<f32> = hard.sum_dim(0).into_data().try_to_vec::<f32>().expect("f32");
        let z: f32 = [0.0f32, 1.0, 2.0].iter().map(|x| x.exp()).sum();
        for (k, count) in counts.iter().enumerate() {
            let p = (k as f32).exp() / z;
            let freq = count / n as f32;
            // 4 standard errors of a binomial frequency.
            let tolerance = 4.0 * (p * (1.0 - p) / n as f32).sqrt();
            assert!((freq - p).abs() < tolerance, "class {k}: {freq} vs {p}");
        }
        // Soft samples sum to 1 per row and get sharper as tau falls.
        let mean_max = |tau: f64, noise: &mut Noise| -> f32 {
            let soft = gumbel_softmax(logits.clone(), tau, false, noise);
            let sums: Vec<f32> = soft.clone().sum_dim(1).into_data().try_to_vec::<f32>().expect("f32");
            assert!(sums.iter().all(|s| (s - 1.0).abs() < 1e-5));
            soft.max_dim(1).mean().into_scalar()
        };
        let (sharp, smooth) = (mean_max(0.1, &mut noise), mean_max(5.0, &mut noise));
        assert!(0.9 < sharp && smooth < 0.6, "tau 0.1 gives {sharp}, tau 5 gives {smooth}");
    }

    #[test]
    fn gumbel_noise_has_the_gumbel_mean_and_variance() {
        // Gumbel(0, 1): mean = Euler-Mascheroni 0.5772, variance pi^2 / 6.
        let mut noise = Noise::new(ChaCha8Rng::seed_from_u64(5));
        let g: Vec<f32> = noise.gumbel([50_000], &device()).into_data().try_to_vec::<f32>().expect("f32");
        let mean = g.iter().map(|&x| f64::from(x)).sum::<f64>() / g.len() as f64;
        let var = g.iter().map(|&x| (f64::from(x) - mean).powi(2)).sum::<f64>() / g.len() as f64;
        assert!((mean - 0.5772).abs() < 0.02, "mean {mean}");
        assert!((var - std::f64::consts::PI.powi(2) / 6.0).abs() < 0.05, "variance {var}");
    }

    /// Two steps of a 2-layer GRU (zero state, then the first step's state), fused and
    /// on burn-nn's ops: the logits, and the gradients of a weighted sum of them with
    /// respect to the input and every weight and bias of every gate, agree.
    #[test]
    fn the_fused_gru_steps_and_differentiates_as_burns_gru() {
        let device = Device::flex().autodiff();
        let (rows, d_in) = (37, 3);
        let gru = StackedGru::new(d_in, 16, 4, 2, &device);
        let draw = |shape: [usize; 2], seed: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let values: Vec<f32> = (0..shape[0] * shape[1]).map(|_| rng.random_range(-2.0f32..2.0)).collect();
            Tensor::<2>::from_data(TensorData::new(values, shape), &device)
        };
        let (x, weights) = (draw([rows, d_in], 1).require_grad(), draw([rows, 4], 2));
        let objective = |step: &dyn Fn(Tensor<2>, Option<Vec<Tensor<2>>>) -> (Tensor<2>, Vec<Tensor<2>>)| {
            let (first, state) = step(x.clone(), None);
            let (second, _) = step(x.clone().mul_scalar(0.5), Some(state));
            ((first + second.clone()) * weights.clone()).sum()
        };
        let fused = FusedGru::new(&gru);
        let (burn_loss, fused_loss) = (objective(&|x, s| gru.step(x, s)), objective(&|x, s| fused.step(x, s)));
        let values = |tensor: Tensor<2>| tensor.into_data().try_to_vec::<f32>().expect("f32");
        let close = |name: &str, want: Vec<f32>, got: Vec<f32>| assert_close(name, &want, &got);
        close("loss", vec![burn_loss.clone().into_scalar()], vec![fused_loss.clone().into_scalar()]);
        let (burn_grads, fused_grads) = (burn_loss.backward(), fused_loss.backward());
        let grad = |tensor: Tensor<2>, grads: &Gradients| values(tensor.grad(grads).expect("a gradient"));
        close("d x", grad(x.clone(), &burn_grads), grad(x.clone(), &fused_grads));
        for (index, layer) in gru.layers.iter().enumerate() {
            for (gate, controller) in [("r", &layer.reset_gate), ("z", &layer.update_gate), ("n", &layer.new_gate)] {
                for (side, linear) in [("input", &controller.input_transform), ("hidden", &controller.hidden_transform)]
                {
                    let name = format!("layer {index} gate {gate} {side}");
                    close(&name, grad(linear.weight.val(), &burn_grads), grad(linear.weight.val(), &fused_grads));
                    let bias = linear.bias.as_ref().expect("bias").val();
                    let bias_grad = |grads: &Gradients| values(bias.grad(grads).expect("a gradient").unsqueeze::<2>());
                    close(&format!("{name} bias"), bias_grad(&burn_grads), bias_grad(&fused_grads));
                }
            }
        }
    }

    /// The pair MLP at the real pairs of a padded batch (window 0: 3 real agents of 4,
    /// window 1: all 4) equals the dense form read at those pairs, scales included, and
    /// the scatter and receiver sums put the rows back where the dense form has them.
    #[test]
    fn the_pair_mlp_at_the_real_pairs_is_the_dense_one_read_there() {
        let device = device();
        let (batch, n, d) = (2, 4, 5);
        let mlp = PairMlp::new(d, 8, 3, 3, &device);
        let a = Tensor::<3>::random([batch, n, d], burn::tensor::Distribution::Default, &device);
        let b = Tensor::<3>::random([batch, n, d], burn::tensor::Distribution::Default, &device);
        let scale = Tensor::<3>::random([batch, n, n], burn::tensor::Distribution::Default, &device);
        let node = Tensor::<2>::from_data(
            TensorData::new(vec![1.0f32, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0], [batch, n]),
            &device,
        );
        let eye = Tensor::<2>::eye(n, &device).unsqueeze::<3>();
        let mask = node.clone().unsqueeze_dim::<3>(2) * node.unsqueeze_dim::<3>(1) * eye.neg().add_scalar(1.0);
        let pairs = Pairs::of(&mask);
        assert_eq!(pairs.len(), 3 * 2 + 4 * 3);
        let dense = mlp.forward(a.clone(), b.clone(), Some(scale.clone()), Some(scale.clone().swap_dims(1, 2)));
        let (a_again, b_again, scale_again) = (a.clone(), b.clone(), scale.clone());
        let (left, right) = (pairs.at(scale.clone(), false), pairs.at(scale, true));
        let compact = mlp.forward_at(a, b, &pairs, Some(left), Some(right));
        let values = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32");
        assert_close("pairs", &values(pairs.rows(dense.clone())), &values(compact.clone()));
        let masked = dense * mask.clone().unsqueeze_dim::<4>(3);
        let flat = |t: Tensor<4>| t.into_data().try_to_vec::<f32>().expect("f32");
        assert_close("scatter", &flat(masked.clone()), &flat(pairs.scatter(compact.clone())));
        let sums = masked.clone().sum_dim(2).reshape([batch * n, 3]);
        assert_close("sums", &values(sums), &values(pairs.sum_by_receiver(compact).reshape([batch * n, 3])));
        // sum_j w_ij f_ij with the last layer after the sum.
        let w = Tensor::<3>::random([batch, n, n], burn::tensor::Distribution::Default, &device);
        let want = (masked * w.clone().unsqueeze_dim::<4>(3)).sum_dim(2).reshape([batch * n, 3]);
        let scales = (Some(pairs.at(scale_again.clone(), false)), Some(pairs.at(scale_again, true)));
        let got = mlp.weighted_sum_at(a_again.clone(), b_again, &pairs, scales, pairs.at(w, false));
        assert_close("weighted sums", &values(want), &values(got.reshape([batch * n, 3])));
    }

    #[test]
    fn the_split_pair_mlp_equals_the_mlp_on_the_concatenation() {
        let device = device();
        let mlp = PairMlp::new(3, 5, 2, 3, &device);
        let a = Tensor::<3>::random([2, 4, 3], burn::tensor::Distribution::Default, &device);
        let b = Tensor::<3>::random([2, 4, 3], burn::tensor::Distribution::Default, &device);
        let scale = Tensor::<3>::random([2, 4, 4], burn::tensor::Distribution::Default, &device);
        let got = mlp.forward(a.clone(), b.clone(), Some(scale.clone()), None);
        assert_eq!(got.dims(), [2, 4, 4, 2]);
        // Reference: build [s_ij a_i, b_j] explicitly and apply the unsplit layers.
        let ai = a.unsqueeze_dim::<4>(2).expand([2, 4, 4, 3]) * scale.unsqueeze_dim::<4>(3);
        let bj = b.unsqueeze_dim::<4>(1).expand([2, 4, 4, 3]);
        let cat = Tensor::cat(vec![ai, bj], 3); // [2, 4, 4, 6]
        let w = Tensor::cat(vec![mlp.left.weight.val(), mlp.right.weight.val()], 0); // [6, 5]
        let first = cat.matmul(w.unsqueeze::<4>()) + mlp.left.bias.as_ref().expect("bias").val().unsqueeze::<4>();
        let want = mlp.rest.forward(relu(first));
        let diff: f32 = (got - want).abs().max().into_scalar();
        assert!(diff < 1e-5, "max difference {diff}");
    }

    #[test]
    fn weighted_softmax_ignores_zero_weights_and_empty_rows() {
        let device = device();
        let scores = Tensor::<2>::from_data([[1.0f32, 2.0, 3.0], [1.0, 1.0, 1.0]], &device);
        let weights = Tensor::<2>::from_data([[1.0f32, 0.0, 1.0], [0.0, 0.0, 0.0]], &device);
        let got: Vec<f32> = weighted_softmax(scores, weights).into_data().try_to_vec::<f32>().expect("f32");
        let e = 2.0f32.exp();
        let want = [1.0 / (1.0 + e), 0.0, e / (1.0 + e), 0.0, 0.0, 0.0];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
    }
}
