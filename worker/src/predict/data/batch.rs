//! Batches of windows with variable agent counts: padding, masks, normalisation.
//! It implements the input preparation of the paper's Section IV (scene-centred coordinates).
//!
//! A [`Batch`] is a set of flat `f32` buffers with documented shapes, ready to be
//! handed to a tensor library. Agents of a window fill the first rows of its block
//! and the rest is zero padding flagged by the mask. Coordinates are relative to
//! the centroid of the window's agents at the last observed frame and optionally
//! rotated about it; the offset and angle are kept so that predictions can be
//! mapped back with [`Batch::to_source_frame`]. A batch is reusable: refilling it
//! reuses its buffers.

use rand::Rng;
use rand::seq::SliceRandom;

use super::window::WindowSet;

/// One batch of windows, padded to the largest agent count among them.
///
/// Shapes use `batch_size` windows, `max_agents` agent rows per window and
/// `n_frames = obs_len + pred_len`; all buffers are row-major.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Windows in the batch.
    pub batch_size: usize,
    /// Agent rows per window (the largest agent count in the batch).
    pub max_agents: usize,
    /// Frames per window.
    pub n_frames: usize,
    /// Observed frames (the first `obs_len` of each track).
    pub obs_len: usize,
    /// Normalised positions, `[batch_size, max_agents, n_frames, 2]`; padding is 0.
    pub positions: Vec<f32>,
    /// 1.0 for a real agent, 0.0 for padding, `[batch_size, max_agents]`.
    pub mask: Vec<f32>,
    /// Real agents per window, `[batch_size]`.
    pub n_agents: Vec<usize>,
    /// The centroid subtracted from each window, in the set's unit, `[batch_size, 2]`.
    pub offsets: Vec<f32>,
    /// The rotation applied after centring, radians counter-clockwise, `[batch_size]`
    /// (all 0 without augmentation).
    pub rotations: Vec<f32>,
    /// Agent type codes ([`super::AgentType::code`]), `[batch_size, max_agents]`;
    /// empty when the set has no types; padding is -1.
    pub agent_types: Vec<i64>,
    /// Ground-truth group ids, `[batch_size, max_agents, n_frames]`; empty when the
    /// set has no groups; padding is -1.
    pub groups: Vec<i64>,
    /// Agents at the last observed frame per window (for the difficult subset), `[batch_size]`.
    pub n_visible_at_last_obs: Vec<usize>,
    /// Index in the [`WindowSet`] of each window, `[batch_size]`.
    pub window_indices: Vec<usize>,
}

impl Batch {
    /// Builds a batch of the windows at `indices`, without rotation.
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn assemble(set: &WindowSet, indices: &[usize]) -> Self {
        let mut batch = Self::default();
        batch.fill(set, indices);
        batch
    }

    /// Refills this batch with the windows at `indices`, without rotation,
    /// reusing its buffers.
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn fill(&mut self, set: &WindowSet, indices: &[usize]) {
        self.fill_with(set, indices, |_| 0.0);
    }

    /// Refills this batch with the windows at `indices`, each rotated about its
    /// centroid by an angle drawn uniformly from `[0, 2 pi)` with `rng`
    /// (training-time augmentation; pass a seeded `rand_chacha` generator).
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn fill_rotated<R: Rng + ?Sized>(&mut self, set: &WindowSet, indices: &[usize], rng: &mut R) {
        self.fill_with(set, indices, |_| rng.random_range(0.0..std::f32::consts::TAU));
    }

    fn fill_with(&mut self, set: &WindowSet, indices: &[usize], mut angle_of: impl FnMut(usize) -> f32) {
        let protocol = set.protocol();
        let n_frames = protocol.n_frames();
        let obs_len = protocol.obs_len;
        let batch_size = indices.len();
        let max_agents = indices.iter().map(|&index| set.window(index).n_agents()).max().unwrap_or(0);
        self.batch_size = batch_size;
        self.max_agents = max_agents;
        self.n_frames = n_frames;
        self.obs_len = obs_len;
        let track_len = n_frames * 2;

        reset(&mut self.positions, batch_size * max_agents * track_len, 0.0);
        reset(&mut self.mask, batch_size * max_agents, 0.0);
        reset(&mut self.offsets, batch_size * 2, 0.0);
        reset(&mut self.rotations, batch_size, 0.0);
        self.n_agents.clear();
        self.n_visible_at_last_obs.clear();
        self.window_indices.clear();
        self.window_indices.extend_from_slice(indices);
        reset(&mut self.agent_types, if set.has_agent_types() { batch_size * max_agents } else { 0 }, -1);
        reset(&mut self.groups, if set.has_groups() { batch_size * max_agents * n_frames } else { 0 }, -1);

        for (b, &index) in indices.iter().enumerate() {
            let window = set.window(index);
            let n_agents = window.n_agents();
            self.n_agents.push(n_agents);
            self.n_visible_at_last_obs.push(window.n_visible_at_last_obs);

            // Centroid of the real agents at the last observed frame (f64 sums).
            let last_obs = obs_len.max(1) - 1;
            let (mut cx, mut cy) = (0.0f64, 0.0f64);
            for agent in 0..n_agents {
                let at = (agent * n_frames + last_obs) * 2;
                cx += f64::from(window.positions[at]);
                cy += f64::from(window.positions[at + 1]);
            }
            let (cx, cy) = ((cx / n_agents as f64) as f32, (cy / n_agents as f64) as f32);
            self.offsets[b * 2] = cx;
            self.offsets[b * 2 + 1] = cy;
            let angle = angle_of(b);
            self.rotations[b] = angle;
            let (sin, cos) = angle.sin_cos();

            let block = b * max_agents * track_len;
            let out = &mut self.positions[block..block + n_agents * track_len];
            for (dst, src) in out.chunks_exact_mut(2).zip(window.positions.chunks_exact(2)) {
                // x' = R(angle) (x - c)
                let (dx, dy) = (src[0] - cx, src[1] - cy);
                dst[0] = cos * dx - sin * dy;
                dst[1] = sin * dx + cos * dy;
            }
            self.mask[b * max_agents..b * max_agents + n_agents].fill(1.0);
            if let Some(types) = window.agent_types {
                for (dst, agent_type) in self.agent_types[b * max_agents..].iter_mut().zip(types) {
                    *dst = agent_type.code();
                }
            }
            if let Some(groups) = window.groups {
                let start = b * max_agents * n_frames;
                self.groups[start..start + groups.len()].copy_from_slice(groups);
            }
        }
    }

    /// Windows `windows` of this batch as a batch of their own, padded to the largest
    /// agent count among them (their positions, rotations and offsets as drawn here).
    ///
    /// # Panics
    /// If the range is out of bounds.
    pub fn select(&self, windows: std::ops::Range<usize>) -> Batch {
        let (n, frames) = (self.max_agents, self.n_frames);
        let n_agents = self.n_agents[windows.clone()].to_vec();
        let rows = n_agents.iter().copied().max().unwrap_or(0);
        Batch {
            batch_size: windows.len(),
            max_agents: rows,
            n_frames: frames,
            obs_len: self.obs_len,
            positions: agent_rows(&self.positions, windows.clone(), n, rows, frames * 2),
            mask: agent_rows(&self.mask, windows.clone(), n, rows, 1),
            n_agents,
            offsets: self.offsets[windows.start * 2..windows.end * 2].to_vec(),
            rotations: self.rotations[windows.clone()].to_vec(),
            agent_types: agent_rows(&self.agent_types, windows.clone(), n, rows, 1),
            groups: agent_rows(&self.groups, windows.clone(), n, rows, frames),
            n_visible_at_last_obs: self.n_visible_at_last_obs[windows.clone()].to_vec(),
            window_indices: self.window_indices[windows].to_vec(),
        }
    }

    /// Maps normalised points of window `b` back to the set's frame, in place:
    /// `x = R(-angle) x' + c`. `points` is any number of `(x, y)` pairs (a
    /// `[.., 2]` buffer such as one agent's predicted track).
    ///
    /// # Panics
    /// If `b` is out of range or `points` has odd length.
    #[cfg(test)]
    pub fn to_source_frame(&self, b: usize, points: &mut [f32]) {
        assert!(b < self.batch_size, "window {b} is not in a batch of {}", self.batch_size);
        assert!(points.len().is_multiple_of(2), "points must be (x, y) pairs");
        let (cx, cy) = (self.offsets[b * 2], self.offsets[b * 2 + 1]);
        let (sin, cos) = self.rotations[b].sin_cos();
        for point in points.chunks_exact_mut(2) {
            let (x, y) = (point[0], point[1]);
            point[0] = cos * x + sin * y + cx;
            point[1] = -sin * x + cos * y + cy;
        }
    }
}

/// The batches of `batch_size` windows that cover `windows`, at most `limit` of them
/// (0: no limit): an epoch's training batches, an evaluation's batches.
pub fn batch_count(windows: usize, batch_size: usize, limit: usize) -> usize {
    let all = windows.div_ceil(batch_size.max(1));
    match limit {
        0 => all,
        limit => all.min(limit),
    }
}

/// A shuffled order of `0..n_windows` for one epoch, drawn with `rng`.
pub fn epoch_order<R: Rng + ?Sized>(n_windows: usize, rng: &mut R) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n_windows).collect();
    order.shuffle(rng);
    order
}

/// The first `rows` agent rows (`width` values each) of windows `windows` of a
/// buffer with `n` agent rows per window; empty for an empty buffer.
fn agent_rows<T: Copy>(buffer: &[T], windows: std::ops::Range<usize>, n: usize, rows: usize, width: usize) -> Vec<T> {
    if buffer.is_empty() {
        return Vec::new();
    }
    windows.flat_map(|b| &buffer[b * n * width..(b * n + rows) * width]).copied().collect()
}

fn reset<T: Copy>(buffer: &mut Vec<T>, len: usize, value: T) {
    buffer.clear();
    buffer.resize(len, value);
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::predict::data::{Extras, NewWindow, Protocol, Unit};

    /// Windows of 2 observed + 1 predicted frames with the given tracks, one
    /// `[n_frames, 2]` track per agent, and group id 10 * agent index.
    fn set_of(windows: &[Vec<[f32; 6]>]) -> WindowSet {
        let protocol = Protocol { obs_len: 2, pred_len: 1, dt: 0.4, unit: Unit::Metres };
        let mut set = WindowSet::new(protocol, Extras::Groups);
        let source = set.add_source("s");
        for tracks in windows {
            let ids: Vec<i64> = (0..tracks.len() as i64).collect();
            let positions: Vec<f32> = tracks.iter().flatten().copied().collect();
            let groups: Vec<i64> = ids.iter().flat_map(|&id| [10 * id; 3]).collect();
            set.push(NewWindow {
                source,
                start_frame: 0,
                frame_step: 1,
                agent_ids: &ids,
                positions: &positions,
                agent_types: None,
                groups: Some(&groups),
                n_visible_at_last_obs: tracks.len() + 1,
            });
        }
        set
    }

    fn two_windows() -> WindowSet {
        set_of(&[
            vec![[0.0, 0.0, 1.0, 1.0, 2.0, 2.0]],
            vec![[0.0, 0.0, 3.0, 0.0, 6.0, 0.0], [0.0, 3.0, 0.0, 6.0, 0.0, 9.0], [9.0, 9.0, 6.0, 3.0, 3.0, -3.0]],
        ])
    }

    #[test]
    fn it_pads_and_masks_windows_of_different_sizes() {
        let set = two_windows();
        let batch = Batch::assemble(&set, &[0, 1]);
        assert_eq!((batch.batch_size, batch.max_agents, batch.n_frames, batch.obs_len), (2, 3, 3, 2));
        assert_eq!(batch.positions.len(), 2 * 3 * 3 * 2);
        assert_eq!(batch.mask, vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        assert_eq!(batch.n_agents, vec![1, 3]);
        assert_eq!(batch.n_visible_at_last_obs, vec![2, 4]);
        // Window 0 is centred on its only agent at frame 1, (1, 1); its padding is zero.
        assert_eq!(&batch.positions[..6], &[-1.0, -1.0, 0.0, 0.0, 1.0, 1.0]);
        assert!(batch.positions[6..18].iter().all(|&v| v == 0.0));
        // Window 1's centroid at frame 1 is ((3 + 0 + 6) / 3, (0 + 6 + 3) / 3) = (3, 3).
        assert_eq!(&batch.offsets, &[1.0, 1.0, 3.0, 3.0]);
        assert_eq!(&batch.positions[18..24], &[-3.0, -3.0, 0.0, -3.0, 3.0, -3.0]);
        assert_eq!(batch.rotations, vec![0.0, 0.0]);
        assert!(batch.agent_types.is_empty());
        assert_eq!(&batch.groups[..9], &[0, 0, 0, -1, -1, -1, -1, -1, -1]);
        assert_eq!(&batch.groups[9..], &[0, 0, 0, 10, 10, 10, 20, 20, 20]);
    }

    #[test]
    fn it_maps_rotated_batches_back_to_the_source_frame() {
        let set = two_windows();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut batch = Batch::default();
        batch.fill_rotated(&set, &[1, 0], &mut rng);
        assert!(batch.rotations.iter().all(|&angle| 0.0 < angle && angle < std::f32::consts::TAU));
        for (b, &index) in batch.window_indices.iter().enumerate() {
            let window = set.window(index);
            let n = window.n_agents();
            let block = &batch.positions[b * batch.max_agents * 6..(b * batch.max_agents + n) * 6];
            // The centroid at the last observed frame is the origin.
            let (sx, sy) = (0..n).fold((0.0, 0.0), |(sx, sy), a| (sx + block[a * 6 + 2], sy + block[a * 6 + 3]));
            assert!(sx.abs() < 1e-5 && sy.abs() < 1e-5, "centroid ({sx}, {sy})");
            let mut back = block.to_vec();
            batch.to_source_frame(b, &mut back);
            for (got, want) in back.iter().zip(window.positions) {
                assert!((got - want).abs() < 1e-5, "{got} vs {want}");
            }
        }
        // The same seed gives the same angles.
        let mut again = Batch::default();
        again.fill_rotated(&set, &[1, 0], &mut ChaCha8Rng::seed_from_u64(7));
        assert_eq!(again.rotations, batch.rotations);
    }

    #[test]
    fn it_reuses_its_buffers_without_stale_values() {
        let set = two_windows();
        let mut batch = Batch::assemble(&set, &[1, 1]);
        batch.fill(&set, &[0]);
        assert_eq!((batch.batch_size, batch.max_agents), (1, 1));
        assert_eq!(batch.positions, vec![-1.0, -1.0, 0.0, 0.0, 1.0, 1.0]);
        assert_eq!(batch.mask, vec![1.0]);
        assert_eq!(batch.window_indices, vec![0]);
    }

    #[test]
    fn a_selection_is_the_batch_of_its_windows() {
        let set = set_of(&[
            vec![[0.0, 0.0, 1.0, 1.0, 2.0, 2.0]],
            vec![[0.0, 0.0, 3.0, 0.0, 6.0, 0.0], [0.0, 3.0, 0.0, 6.0, 0.0, 9.0]],
            vec![[0.0, 0.0, 3.0, 0.0, 6.0, 0.0], [0.0, 3.0, 0.0, 6.0, 0.0, 9.0], [9.0, 9.0, 6.0, 3.0, 3.0, -3.0]],
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut whole = Batch::default();
        whole.fill_rotated(&set, &[0, 1, 2], &mut rng);
        // Windows 0 and 1 repacked to 2 agent rows, their rotations kept.
        let part = whole.select(0..2);
        let mut alone = Batch::default();
        alone.fill_with(&set, &[0, 1], |b| whole.rotations[b]);
        assert_eq!((part.batch_size, part.max_agents), (2, 2));
        for (got, want) in
            [(&part.positions, &alone.positions), (&part.mask, &alone.mask), (&part.offsets, &alone.offsets)]
        {
            assert_eq!(got, want);
        }
        assert_eq!(
            (&part.groups, &part.n_agents, &part.window_indices),
            (&alone.groups, &alone.n_agents, &alone.window_indices)
        );
        assert_eq!((&part.rotations, &part.n_visible_at_last_obs), (&alone.rotations, &alone.n_visible_at_last_obs));
        assert_eq!(whole.select(2..3).positions, whole.positions[2 * 3 * 6..]);
    }

    #[test]
    fn it_shuffles_reproducibly() {
        let order = epoch_order(10, &mut ChaCha8Rng::seed_from_u64(1));
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..10).collect::<Vec<_>>());
        assert_ne!(order, sorted, "a shuffle of 10 is almost never the identity");
        assert_eq!(order, epoch_order(10, &mut ChaCha8Rng::seed_from_u64(1)));
    }
}
