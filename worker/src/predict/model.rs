//! The whole predictor: encoder, decoder and the dynamic evolution of relations (Section IV-D).
//! Implements the sliding-window re-inference, GRU-CG / GRU-HG over q(z_beta) and the iterative decoding.
//!
//! One [`RelationalPredictor::rollout`] predicts the whole future in relational steps
//! beta = 0, 1, ...: step beta encodes the last T_h frames (ground truth, then the
//! model's own predicted means as the window slides into the future), samples
//! the relations and decodes `period` frames. A dynamic branch passes each
//! step's relation distribution through its GRU; a static branch infers once at
//! beta = 0 and keeps that sample while the window still slides (`static_decoding:
//! one_shot` decodes the whole future at once instead). The encoder's first step runs
//! once for all K samples.

use std::sync::Arc;

use burn::module::Module;
use burn::tensor::activation::{sigmoid, softmax};
use burn::tensor::{Device, Tensor};

use super::config::{Inference, Membership, ModelConfig};
use super::decoder::{Decoder, HostEdgeFns, Relations};
use super::encoder::{Encoder, PairwiseCode};
use super::host::{HostEncoder, HostError, HostGru};
use super::nn::{Evolution, Noise, StackedGru, gumbel_softmax};

/// The relational trajectory predictor. Should be created with [`RelationalPredictor::new`].
#[derive(Module, Debug)]
pub struct RelationalPredictor {
    /// Relational reasoning (Section IV-B).
    pub encoder: Encoder,
    /// Relation-based prediction (Section IV-C).
    pub decoder: Decoder,
    /// GRU-CG over the edge-type distributions.
    pub gru_cg: StackedGru,
    /// GRU-HG over the hyperedge-type distributions.
    pub gru_hg: StackedGru,
    /// The resolved configuration.
    #[module(skip)]
    pub config: ModelConfig,
}

/// What one rollout produced.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// Predicted position means, `[k * batch, n, pred_len, 2]`, sample-major rows.
    pub means: Tensor<4>,
    /// q(z'_CG,beta) for each relational step, `[k * batch, n, n, edge_types]`.
    pub edge_probs: Vec<Tensor<4>>,
    /// q(z'_HG,beta) for each relational step, `[k * batch, M, hyperedge_types]`.
    pub hyperedge_probs: Vec<Tensor<3>>,
    /// Membership probabilities I_PIM of the first step, `[batch, n, M]`.
    pub membership: Option<Tensor<3>>,
    /// The sampled incidence matrix f_im of each relational step at which the
    /// group branch was inferred (the same steps as `hyperedge_probs`),
    /// `[k * batch, n, M]`, zero on padded agents.
    pub incidences: Vec<Tensor<3>>,
    /// The first step's edge mask, `[k * batch, n, n]`.
    pub edge_mask: Tensor<3>,
}

/// Inputs of a rollout.
#[derive(Debug, Clone)]
pub struct RolloutInput {
    /// Observed positions, `[batch, n, obs_len, 2]`.
    pub observed: Tensor<4>,
    /// 1 for real agents, `[batch, n]`.
    pub mask: Tensor<2>,
    /// When set, every predicted displacement gets N(0, sigma^2) noise, so each
    /// sample is drawn from the predicted Gaussian (and the sliding window reads the
    /// drawn positions); `None`: the means.
    pub output_sigma: Option<f64>,
    /// Which code runs the encoder's pairwise part, GRU-CG / GRU-HG and the decoder's
    /// edge functions (the same values either way).
    pub kernels: Kernels,
}

/// Which code runs a rollout's hot spots.
#[derive(Debug, Clone, Default)]
pub enum Kernels {
    /// burn's ops, on any device and differentiable (training).
    #[default]
    Burn,
    /// The host kernels of [`host`](super::host) with the model's weights
    /// ([`RelationalPredictor::host_kernels`], copied once for many rollouts); used only on
    /// burn-flex without autodiff, burn's ops elsewhere.
    Host(Arc<HostKernels>),
}

/// The modules the host kernels replace, copied to the host: the encoder's pairwise
/// part, the decoder's edge functions, GRU-CG and GRU-HG. Should be created with
/// [`RelationalPredictor::host_kernels`].
#[derive(Debug, Clone)]
pub struct HostKernels {
    encoder: HostEncoder,
    edge_fns: HostEdgeFns,
    gru_cg: HostGru,
    gru_hg: HostGru,
}

impl RelationalPredictor {
    /// A freshly initialised predictor (parameters from the device's seed).
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let gru = |types| StackedGru::new(types, config.gru_hidden, types, 2, device);
        Self {
            encoder: Encoder::new(config, device),
            decoder: Decoder::new(config, device),
            gru_cg: gru(config.edge_types),
            gru_hg: gru(config.hyperedge_types),
            config: config.clone(),
        }
    }

    /// Copies the modules the host kernels replace to the host.
    pub fn host_kernels(&self) -> Result<HostKernels, HostError> {
        Ok(HostKernels {
            encoder: HostEncoder::new(&self.encoder)?,
            edge_fns: self.decoder.host_edge_fns()?,
            gru_cg: HostGru::new(&self.gru_cg.layers, &self.gru_cg.head)?,
            gru_hg: HostGru::new(&self.gru_hg.layers, &self.gru_hg.head)?,
        })
    }

    /// Predicts the future `k` times per window with the relations sampled by
    /// Gumbel-softmax: soft samples when `hard` is false (training), straight-through
    /// one-hot samples when true (evaluation). `variant` selects which branches run
    /// (the model's own config, or its warm-up form).
    ///
    /// # Shapes
    /// - `input.observed`: `[batch, n, obs_len, 2]`; `input.mask`: `[batch, n]`
    /// - output means: `[k * batch, n, pred_len, 2]`
    ///
    /// # Panics
    /// If the observed length is shorter than the encoding horizon.
    pub fn rollout(
        &self,
        input: &RolloutInput,
        variant: &ModelConfig,
        k: usize,
        hard: bool,
        noise: &mut Noise,
    ) -> Rollout {
        let [_, _, obs_len, _] = input.observed.dims();
        let horizon = variant.encoding_horizon;
        assert!(horizon <= obs_len, "{obs_len} observed frames for an encoding horizon of {horizon}");
        let (pred_len, period) = (variant.pred_len, self.decoder.period);
        let mask_k = input.mask.clone().repeat_dim(0, k); // [k batch, n]

        // The host kernels read and write host memory and have no gradient: burn-flex without autodiff only.
        let kernels = match &input.kernels {
            Kernels::Host(kernels) if input.observed.device() == Device::flex() => Some(kernels.as_ref()),
            _ => None,
        };
        let encode = |window: Tensor<4>, mask: Tensor<2>| match kernels {
            Some(kernels) => kernels.encoder.pairwise(window, mask),
            None => self.encoder.pairwise(window, mask),
        };
        // Beta = 0 reads only ground truth: encode once, then repeat for the K samples.
        let first = encode(input.observed.clone().narrow(2, obs_len - horizon, horizon), input.mask.clone());
        let membership = variant.group.is_on().then(|| self.membership_probs(first.membership_logits.clone()));
        let mut code = first.repeat(k);
        let edge_mask = code.edge_mask.clone();

        let mut track = input.observed.clone().narrow(2, obs_len - horizon, horizon).repeat_dim(0, k); // [k batch, n, horizon, 2]
        let mut means = Vec::new();
        let mut state = Relational {
            gru_cg: Evolution::new(&self.gru_cg, kernels.map(|kernels| &kernels.gru_cg)),
            gru_hg: Evolution::new(&self.gru_hg, kernels.map(|kernels| &kernels.gru_hg)),
            static_edges: None,
            static_hyperedges: None,
            edge_probs: Vec::new(),
            hyperedge_probs: Vec::new(),
            incidences: Vec::new(),
        };
        let draw = Draw { variant, hard, k };
        let edge_fns = kernels.map(|kernels| &kernels.edge_fns);
        for beta in 0..pred_len.div_ceil(period) {
            if 0 < beta {
                // The window slides over the model's own predicted means.
                let len = track.dims()[2];
                code = encode(track.clone().narrow(2, len - horizon, horizon), mask_k.clone());
            }
            // What GRU-CG and the decoder's pair functions read: at beta = 0 every sample has
            // the same window, so they run once on the batch's rows (`code` repeats them).
            let shared = if beta == 0 { &first } else { &code };
            let edges = self.sample_edges(beta, &code, shared, &draw, noise, &mut state);
            let hyperedges = self.sample_hyperedges(&code, &draw, noise, &mut state);
            let relations = Relations { edges, hyperedges };
            let displacement = self.decoder.forward(&code, shared, &relations, edge_fns); // [k batch, n, period, 2]
            let steps = period.min(pred_len - beta * period);
            let future = next_means(&track, displacement, steps, input.output_sigma, noise); // [k batch, n, steps, 2]
            means.push(future.clone());
            track = Tensor::cat(vec![track, future], 2);
        }
        let Relational { edge_probs, hyperedge_probs, incidences, .. } = state;
        Rollout { means: Tensor::cat(means, 2), edge_probs, hyperedge_probs, membership, incidences, edge_mask }
    }

    /// z_CG of relational step `beta`: none, the static branch's one sample (drawn at
    /// the first step), or GRU-CG's evolution of q(z_CG) read from `shared`'s edges.
    fn sample_edges(
        &self,
        beta: usize,
        code: &PairwiseCode,
        shared: &PairwiseCode,
        draw: &Draw<'_>,
        noise: &mut Noise,
        state: &mut Relational<'_>,
    ) -> Option<Tensor<4>> {
        let tau = draw.variant.tau;
        match (draw.variant.pairwise, &state.static_edges) {
            (Inference::None, _) => None,
            (Inference::Static, Some(z)) => Some(z.clone()),
            (Inference::Static, None) => {
                state.edge_probs.push(softmax(code.edge_logits.clone(), 3));
                let z = gumbel_softmax(code.edge_logits.clone(), tau, draw.hard, noise); // [k batch, n, n, L_CG]
                state.static_edges = Some(z.clone());
                Some(z)
            }
            (Inference::Dynamic, _) => {
                // GRU-CG over q(z_CG,beta): rows are the edges of `shared`.
                let [rows, n, _, types] = shared.edge_logits.dims();
                let q = softmax(shared.edge_logits.clone(), 3).reshape([rows * n * n, types]);
                let real = shared.edge_mask.clone().reshape([rows * n * n]); // self-loops and padding are never read
                let logits = state.gru_cg.step(q, Some(real));
                // At beta = 0 the batch's rows stand for the K samples (sample-major).
                let logits = match beta {
                    0 => {
                        state.gru_cg.share(draw.k);
                        if 1 < draw.k { logits.repeat_dim(0, draw.k) } else { logits }
                    }
                    _ => logits,
                };
                let logits = logits.reshape([code.edge_logits.dims()[0], n, n, types]); // [k batch, n, n, L_CG]
                state.edge_probs.push(softmax(logits.clone(), 3));
                Some(gumbel_softmax(logits, tau, draw.hard, noise))
            }
        }
    }

    /// The incidence sample and z_HG of a relational step: none, the static branch's one
    /// sample (drawn at the first step), or fresh ones, the types through GRU-HG when
    /// the branch is dynamic.
    fn sample_hyperedges(
        &self,
        code: &PairwiseCode,
        draw: &Draw<'_>,
        noise: &mut Noise,
        state: &mut Relational<'_>,
    ) -> Option<(Tensor<3>, Tensor<3>)> {
        let group = draw.variant.group;
        if let (Inference::Static, Some(sample)) = (group, &state.static_hyperedges) {
            return Some(sample.clone());
        }
        if group == Inference::None {
            return None;
        }
        let incidence = self.sample_incidence(code, draw.variant, draw.hard, noise); // [k batch, n, M]
        let logits = self.encoder.group(code, incidence.clone()); // [k batch, M, L_HG]
        let logits = match group {
            Inference::Dynamic => {
                let [rows_b, m, types] = logits.dims();
                let q = softmax(logits, 2).reshape([rows_b * m, types]);
                state.gru_hg.step(q, None).reshape([rows_b, m, types])
            }
            _ => logits,
        };
        state.hyperedge_probs.push(softmax(logits.clone(), 2));
        state.incidences.push(incidence.clone());
        let sample = (incidence, gumbel_softmax(logits, draw.variant.tau, draw.hard, noise));
        if group == Inference::Static {
            state.static_hyperedges = Some(sample.clone());
        }
        Some(sample)
    }

    /// I_PIM: the probability of each node being in each hyperedge.
    ///
    /// # Shapes
    /// - `logits`: `[batch, n, M]` -> `[batch, n, M]`
    fn membership_probs(&self, logits: Tensor<3>) -> Tensor<3> {
        match self.config.membership {
            Membership::Independent => sigmoid(logits),
            Membership::OneOf => softmax(logits, 2),
        }
    }

    /// f_im = Gumbel-Softmax(f_PIM(V^1_CG)), zero on padded agents.
    ///
    /// # Shapes
    /// - output: `[batch, n, M]`
    fn sample_incidence(&self, code: &PairwiseCode, variant: &ModelConfig, hard: bool, noise: &mut Noise) -> Tensor<3> {
        let logits = code.membership_logits.clone(); // [batch, n, M]
        let [batch, n, m] = logits.dims();
        let incidence = match variant.membership {
            Membership::Independent => {
                // A two-class Gumbel-softmax per entry: logits (l, 0) for (in, out).
                let pair = Tensor::stack::<4>(vec![logits.clone(), logits.zeros_like()], 3); // [batch, n, M, 2]
                gumbel_softmax(pair, variant.tau, hard, noise).narrow(3, 0, 1).reshape([batch, n, m])
            }
            Membership::OneOf => gumbel_softmax(logits, variant.tau, hard, noise),
        };
        incidence * code.node_mask.clone().unsqueeze_dim::<3>(2)
    }
}

/// How a rollout samples: the variant, hard or soft samples, and K.
struct Draw<'v> {
    variant: &'v ModelConfig,
    hard: bool,
    k: usize,
}

/// What a rollout carries from one relational step to the next: the GRUs' states, a
/// static branch's one sample, and every step's distributions and incidence samples.
struct Relational<'a> {
    gru_cg: Evolution<'a>,
    gru_hg: Evolution<'a>,
    static_edges: Option<Tensor<4>>,
    static_hyperedges: Option<(Tensor<3>, Tensor<3>)>,
    edge_probs: Vec<Tensor<4>>,
    hyperedge_probs: Vec<Tensor<3>>,
    incidences: Vec<Tensor<3>>,
}

/// mu_{t+1} = x_t + dx_t, iterated over the first `steps` of a period's displacements
/// (noised with `output_sigma` when given), from the last position of `track`.
fn next_means(
    track: &Tensor<4>,
    displacement: Tensor<4>,
    steps: usize,
    output_sigma: Option<f64>,
    noise: &mut Noise,
) -> Tensor<4> {
    let len = track.dims()[2];
    let last = track.clone().narrow(2, len - 1, 1); // [k batch, n, 1, 2]
    let mut displacement = displacement.narrow(2, 0, steps); // [k batch, n, steps, 2]
    if let Some(sigma) = output_sigma {
        let [rows, n, _, _] = displacement.dims();
        displacement = displacement + noise.normal([rows, n, steps, 2], &track.device()).mul_scalar(sigma);
    }
    displacement.cumsum(2) + last // [k batch, n, steps, 2]
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::predict::config::Preset;
    use crate::predict::data::{Batch, Part};
    use crate::predict::evaluate::batch_tensors;
    use crate::predict::fixtures;
    use crate::predict::nn::Noise;

    fn noise(seed: u64) -> Noise {
        Noise::new(ChaCha8Rng::seed_from_u64(seed))
    }

    fn host_kernels(model: &RelationalPredictor) -> Kernels {
        Kernels::Host(Arc::new(model.host_kernels().expect("f32 weights")))
    }

    /// Indices of fixture windows with different agent counts, largest last.
    fn mixed_windows(set: &crate::predict::data::WindowSet) -> Vec<usize> {
        let mut by_count: Vec<(usize, usize)> = (0..set.len()).map(|i| (set.window(i).n_agents(), i)).collect();
        by_count.sort_unstable();
        by_count.dedup_by_key(|(count, _)| *count);
        assert!(2 <= by_count.len(), "fixtures have windows of several sizes");
        by_count.into_iter().map(|(_, index)| index).collect()
    }

    #[test]
    fn rollouts_have_the_documented_shapes_for_every_preset() {
        let root = fixtures::dataset_root("shapes");
        let set = fixtures::load(&root, Part::Train);
        let batch = Batch::assemble(&set, &mixed_windows(&set));
        let device = Device::flex();
        let (observed, _, mask) = batch_tensors(&batch, &device);
        let (b, n) = (batch.batch_size, batch.max_agents);
        for preset in [Preset::Scg, Preset::Shg, Preset::ScgShg, Preset::Full, Preset::EqualAttention] {
            let config = fixtures::model_config(preset);
            let model = RelationalPredictor::new(&config, &device);
            let k = 3;
            let input = RolloutInput {
                observed: observed.clone(),
                mask: mask.clone(),
                output_sigma: None,
                kernels: host_kernels(&model),
            };
            let rollout = model.rollout(&input, &config, k, true, &mut noise(1));
            assert_eq!(rollout.means.dims(), [k * b, n, fixtures::PRED, 2], "{preset:?}");
            let steps = if config.is_dynamic() { config.n_periods() } else { 1 };
            let edge_steps = if config.pairwise.is_on() { steps } else { 0 };
            let hyper_steps = if config.group.is_on() { steps } else { 0 };
            assert_eq!((rollout.edge_probs.len(), rollout.hyperedge_probs.len()), (edge_steps, hyper_steps));
            assert_eq!(rollout.incidences.len(), hyper_steps);
            for incidence in &rollout.incidences {
                assert_eq!(incidence.dims(), [k * b, n, config.max_hyperedges]);
            }
            for q in &rollout.edge_probs {
                assert_eq!(q.dims(), [k * b, n, n, config.edge_types]);
            }
            for q in &rollout.hyperedge_probs {
                assert_eq!(q.dims(), [k * b, config.max_hyperedges, config.hyperedge_types]);
            }
            let values: Vec<f32> = rollout.means.into_data().try_to_vec::<f32>().expect("f32");
            assert!(values.iter().all(|v| v.is_finite()), "{preset:?} predicts non-finite values");
        }
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn padded_agents_send_nothing_and_do_not_change_real_predictions() {
        let root = fixtures::dataset_root("masking");
        let set = fixtures::load(&root, Part::Train);
        let batch = Batch::assemble(&set, &mixed_windows(&set));
        let device = Device::flex();
        let config = fixtures::model_config(Preset::Full);
        let model = RelationalPredictor::new(&config, &device);
        // The same batch with garbage written into every padded row.
        let mut garbage = batch.clone();
        let track = batch.n_frames * 2;
        for (row, &m) in batch.mask.iter().enumerate() {
            if m == 0.0 {
                garbage.positions[row * track..(row + 1) * track].fill(1000.0);
            }
        }
        let predict = |batch: &Batch| {
            let (observed, _, mask) = batch_tensors(batch, &device);
            let input = RolloutInput { observed, mask, output_sigma: None, kernels: host_kernels(&model) };
            let rollout = model.rollout(&input, &config, 2, true, &mut noise(9));
            let values: Vec<f32> = rollout.means.into_data().try_to_vec::<f32>().expect("f32");
            values
        };
        let (clean, dirty) = (predict(&batch), predict(&garbage));
        let per_row = fixtures::PRED * 2;
        let mut compared = 0;
        for (row, (a, b)) in clean.chunks(per_row).zip(dirty.chunks(per_row)).enumerate() {
            let agent_row = row % (batch.batch_size * batch.max_agents);
            if batch.mask[agent_row] == 1.0 {
                for (x, y) in a.iter().zip(b) {
                    assert!((x - y).abs() < 1e-4, "row {row}: {x} vs {y}");
                }
                compared += 1;
            }
        }
        assert!(0 < compared && batch.mask.contains(&0.0), "the batch mixes real and padded rows");
        // A window alone gives the same encoder output as inside a padded batch.
        let largest = *batch.window_indices.last().expect("non-empty");
        let smallest = batch.window_indices[0];
        let alone = Batch::assemble(&set, &[smallest]);
        let padded = Batch::assemble(&set, &[smallest, largest]);
        let encode = |batch: &Batch| {
            let (observed, _, mask) = batch_tensors(batch, &device);
            let horizon = config.encoding_horizon;
            let window = observed.narrow(2, fixtures::OBS - horizon, horizon);
            model.encoder.pairwise(window, mask)
        };
        let (a, b) = (encode(&alone), encode(&padded));
        let n = alone.max_agents;
        let logits_b = b.edge_logits.narrow(0, 0, 1).narrow(1, 0, n).narrow(2, 0, n);
        let diff: f32 = (a.edge_logits - logits_b).abs().max().into_scalar();
        assert!(diff < 1e-4, "edge logits differ by {diff} with padding");
        let alpha: Vec<f32> = b.alpha.narrow(0, 0, 1).into_data().try_to_vec::<f32>().expect("f32");
        let width = padded.max_agents;
        for i in 0..width {
            for j in 0..width {
                if n <= i || n <= j {
                    assert_eq!(alpha[i * width + j], 0.0, "attention to or from padding at ({i}, {j})");
                }
            }
        }
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn decoding_from_shared_pairs_matches_decoding_every_copy() {
        use burn::tensor::{Distribution, TensorData};

        use crate::predict::decoder::Relations;
        use crate::predict::nn::gumbel_softmax;

        let device = Device::flex();
        device.seed(3);
        let config = fixtures::model_config(Preset::Full);
        let model = RelationalPredictor::new(&config, &device);
        let (b, n, k) = (2, 5, 3);
        let window = Tensor::<4>::random([b, n, config.encoding_horizon, 2], Distribution::Default, &device);
        let mask = vec![1.0f32, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0];
        let first = model.encoder.pairwise(window, Tensor::<2>::from_data(TensorData::new(mask, [b, n]), &device));
        let code = first.repeat(k);
        let edges = gumbel_softmax(code.edge_logits.clone(), config.tau, true, &mut noise(4));
        let relations = Relations { edges: Some(edges), hyperedges: None };
        let decode = |pairs: &PairwiseCode, host: Option<&crate::predict::decoder::HostEdgeFns>| -> Vec<f32> {
            model.decoder.forward(&code, pairs, &relations, host).into_data().try_to_vec().expect("f32")
        };
        let host = model.decoder.host_edge_fns().expect("f32 weights");
        let (shared, each) = (decode(&first, None), decode(&code, None));
        assert_eq!(shared.len(), k * b * n * config.period() * 2);
        let (host_shared, host_each) = (decode(&first, Some(&host)), decode(&code, Some(&host)));
        for (index, (a, b)) in shared.iter().zip(&each).enumerate() {
            assert!((a - b).abs() < 1e-5, "value {index}: {a} shared vs {b} per copy");
            let (c, d) = (host_shared[index], host_each[index]);
            assert!(
                (a - c).abs() < 1e-5 && (a - d).abs() < 1e-5,
                "value {index}: {a} on burn, {c} and {d} on the host"
            );
        }
        // Soft samples weigh every type: the host path then runs them all and still agrees.
        let soft = Relations {
            edges: Some(gumbel_softmax(code.edge_logits.clone(), config.tau, false, &mut noise(6))),
            hyperedges: None,
        };
        let burn_soft: Vec<f32> =
            model.decoder.forward(&code, &first, &soft, None).into_data().try_to_vec().expect("f32");
        let host_soft: Vec<f32> =
            model.decoder.forward(&code, &first, &soft, Some(&host)).into_data().try_to_vec().expect("f32");
        for (index, (a, c)) in burn_soft.iter().zip(&host_soft).enumerate() {
            assert!((a - c).abs() < 1e-5, "soft value {index}: {a} on burn, {c} on the host");
        }
        // The K copies got different edge samples, so their displacements differ.
        let per_sample = b * n * config.period() * 2;
        assert!(shared[..per_sample] != shared[per_sample..2 * per_sample], "samples differ");
    }

    #[test]
    fn the_host_kernels_give_the_rollout_of_burns_ops() {
        let root = fixtures::dataset_root("host-kernels");
        let set = fixtures::load(&root, Part::Train);
        let batch = Batch::assemble(&set, &mixed_windows(&set));
        let device = Device::flex();
        device.seed(5);
        let (observed, _, mask) = batch_tensors(&batch, &device);
        for preset in [Preset::Full, Preset::Scg, Preset::Shg, Preset::ScgShg, Preset::EqualAttention] {
            let config = fixtures::model_config(preset);
            let model = RelationalPredictor::new(&config, &device);
            let means = |kernels: Kernels| -> Vec<f32> {
                let input =
                    RolloutInput { observed: observed.clone(), mask: mask.clone(), output_sigma: None, kernels };
                model.rollout(&input, &config, 3, true, &mut noise(8)).means.into_data().try_to_vec().expect("f32")
            };
            let (host, burn) = (means(host_kernels(&model)), means(Kernels::Burn));
            for (index, (a, b)) in host.iter().zip(&burn).enumerate() {
                assert!((a - b).abs() < 1e-4, "{preset:?} value {index}: host kernels {a}, burn ops {b}");
            }
        }
        let full = fixtures::model_config(Preset::Full);
        assert!(full.is_dynamic() && 1 < full.n_periods(), "GRU-CG and GRU-HG step more than once");
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn output_noise_draws_samples_around_the_means() {
        let root = fixtures::dataset_root("output-noise");
        let set = fixtures::load(&root, Part::Train);
        let batch = Batch::assemble(&set, &mixed_windows(&set));
        let device = Device::flex();
        let (observed, _, mask) = batch_tensors(&batch, &device);
        let config = fixtures::model_config(Preset::Scg);
        let model = RelationalPredictor::new(&config, &device);
        let k = 4;
        let spread = |sigma: Option<f64>| -> f64 {
            let input = RolloutInput {
                observed: observed.clone(),
                mask: mask.clone(),
                output_sigma: sigma,
                kernels: host_kernels(&model),
            };
            let values: Vec<f32> =
                model.rollout(&input, &config, k, true, &mut noise(2)).means.into_data().try_to_vec().expect("f32");
            let per_sample = values.len() / k;
            // Mean squared distance of samples 1.. from sample 0.
            (1..k)
                .map(|s| {
                    let (a, b) = (&values[..per_sample], &values[s * per_sample..(s + 1) * per_sample]);
                    a.iter().zip(b).map(|(x, y)| f64::from(x - y).powi(2)).sum::<f64>() / per_sample as f64
                })
                .sum::<f64>()
                / (k - 1) as f64
        };
        let (means, drawn) = (spread(None), spread(Some(0.5)));
        assert!(drawn.is_finite() && means * 10.0 + 0.01 < drawn, "spread {means} without noise, {drawn} with");
        std::fs::remove_dir_all(&root).expect("clean up");
    }
}
