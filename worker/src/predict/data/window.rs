//! Fixed-length multi-agent windows: the common scene representation of every loader.
//! It implements the sliding-window protocol of the paper's Section VI-B benchmarks.
//!
//! A window is `n_agents x (obs_len + pred_len)` frames of `(x, y)` for the agents
//! present in every frame of it, with their ids, optional agent types and optional
//! ground-truth group ids. All windows of a [`WindowSet`] share one [`Protocol`]
//! and live in flat buffers (one allocation per field for the whole set, not one
//! per window); [`WindowSet::window`] hands out borrowed views.
//!
//! Loaders fill a [`FrameTable`] per source (a file, a clip, a case) and call
//! [`FrameTable::extract_windows`]: windows never cross sources.

use std::path::Path;

use super::DataError;

/// The unit of a dataset's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unit {
    /// Metres (ETH-UCY, the synthetic crowds; NBA in GroupNet's feet x 28/94).
    Metres,
    /// Pixels of the reference image (SDD).
    Pixels,
}

/// The timing of a set's windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Observed frames per window.
    pub obs_len: usize,
    /// Predicted frames per window.
    pub pred_len: usize,
    /// Seconds between consecutive frames of a window.
    pub dt: f64,
    /// The unit of the coordinates.
    pub unit: Unit,
}

impl Protocol {
    /// Frames per window, `obs_len + pred_len`.
    pub fn n_frames(&self) -> usize {
        self.obs_len + self.pred_len
    }
}

/// What an agent is, where a dataset says (NBA); codes are what batches carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentType {
    /// A basketball player (code 0).
    Player,
    /// The ball (code 1).
    Ball,
}

impl AgentType {
    /// The integer code batches carry: player 0, ball 1.
    pub fn code(self) -> i64 {
        match self {
            Self::Player => 0,
            Self::Ball => 1,
        }
    }
}

/// How the agents of a window are counted for the difficult subset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentCount {
    /// Every agent with a row at the last observed frame, complete track or not.
    /// With this rule ETH's test split has difficult windows (NOTES.md section 2).
    VisibleAtLastObserved,
    /// Only the agents present in all frames of the window (the ones predicted).
    CompleteInWindow,
}

/// Which windows form the paper's "difficult subset" (Table II): those with more
/// than `more_than` agents, counted as `count` says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DifficultRule {
    /// A window is difficult when its agent count exceeds this (the paper: 8).
    #[serde(default = "DifficultRule::default_more_than")]
    pub more_than: usize,
    /// How agents are counted.
    #[serde(default = "DifficultRule::default_count")]
    pub count: AgentCount,
}

impl DifficultRule {
    fn default_more_than() -> usize {
        8
    }

    fn default_count() -> AgentCount {
        AgentCount::VisibleAtLastObserved
    }

    /// Whether a window with `n_complete` complete agents and `n_visible` agents at
    /// its last observed frame is difficult.
    pub fn is_difficult(&self, n_complete: usize, n_visible: usize) -> bool {
        let n = match self.count {
            AgentCount::VisibleAtLastObserved => n_visible,
            AgentCount::CompleteInWindow => n_complete,
        };
        self.more_than < n
    }
}

impl Default for DifficultRule {
    fn default() -> Self {
        Self { more_than: Self::default_more_than(), count: Self::default_count() }
    }
}

/// A borrowed view of one window of a [`WindowSet`].
#[derive(Debug, Clone, Copy)]
pub struct WindowRef<'a> {
    /// Name of the source the window comes from (file stem, scene, clip, case).
    pub source: &'a str,
    /// The source's frame id of the window's first frame.
    pub start_frame: i64,
    /// The source's frame ids between consecutive window frames.
    pub frame_step: i64,
    /// Agent ids, `[n_agents]`.
    pub agent_ids: &'a [i64],
    /// Positions, `[n_agents, n_frames, 2]` in the set's unit, row-major.
    pub positions: &'a [f32],
    /// Agent types, `[n_agents]`, where the dataset has them.
    pub agent_types: Option<&'a [AgentType]>,
    /// Ground-truth group ids, `[n_agents, n_frames]`, where the dataset has them.
    pub groups: Option<&'a [i64]>,
    /// Agents with a row at the last observed frame, complete or not.
    pub n_visible_at_last_obs: usize,
}

impl WindowRef<'_> {
    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.agent_ids.len()
    }
}

/// One window as handed to [`WindowSet::push`].
#[derive(Debug, Clone)]
pub struct NewWindow<'a> {
    /// Index of the source, from [`WindowSet::add_source`].
    pub source: usize,
    /// The source's frame id of the first frame.
    pub start_frame: i64,
    /// The source's frame ids between consecutive frames.
    pub frame_step: i64,
    /// Agent ids, `[n_agents]`.
    pub agent_ids: &'a [i64],
    /// Positions, `[n_agents, n_frames, 2]`.
    pub positions: &'a [f32],
    /// Agent types, `[n_agents]`; required exactly when the set has types.
    pub agent_types: Option<&'a [AgentType]>,
    /// Group ids, `[n_agents, n_frames]`; required exactly when the set has groups.
    pub groups: Option<&'a [i64]>,
    /// Agents with a row at the last observed frame.
    pub n_visible_at_last_obs: usize,
}

#[derive(Debug, Clone, Copy)]
struct WindowMeta {
    source: u32,
    start_frame: i64,
    frame_step: i64,
    agent_start: usize,
    n_agents: usize,
    n_visible_at_last_obs: usize,
}

/// The windows of one split of one dataset, in flat buffers.
///
/// Invariant: every window has `protocol.n_frames()` frames and at least one
/// agent; the type and group buffers exist for all windows or for none.
#[derive(Debug, Clone)]
pub struct WindowSet {
    protocol: Protocol,
    sources: Vec<String>,
    windows: Vec<WindowMeta>,
    agent_ids: Vec<i64>,
    positions: Vec<f32>,
    agent_types: Option<Vec<AgentType>>,
    groups: Option<Vec<i64>>,
}

/// Which optional per-agent fields a [`WindowSet`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extras {
    /// Positions and ids only (ETH-UCY, SDD).
    None,
    /// Agent types (NBA).
    AgentTypes,
    /// Ground-truth group ids per agent and frame (synthetic).
    Groups,
}

impl WindowSet {
    /// An empty set of windows under `protocol`, carrying `extras`.
    pub fn new(protocol: Protocol, extras: Extras) -> Self {
        Self {
            protocol,
            sources: Vec::new(),
            windows: Vec::new(),
            agent_ids: Vec::new(),
            positions: Vec::new(),
            agent_types: (extras == Extras::AgentTypes).then(Vec::new),
            groups: (extras == Extras::Groups).then(Vec::new),
        }
    }

    /// Registers a source name and returns its index for [`NewWindow::source`].
    pub fn add_source(&mut self, name: impl Into<String>) -> usize {
        self.sources.push(name.into());
        self.sources.len() - 1
    }

    /// Appends a window.
    ///
    /// # Panics
    /// If the shapes do not match the protocol, the source is unknown, the window
    /// has no agent, or the optional fields do not match the set's [`Extras`].
    pub fn push(&mut self, window: NewWindow<'_>) {
        let n_frames = self.protocol.n_frames();
        let n_agents = window.agent_ids.len();
        assert!(0 < n_agents, "a window needs at least one agent");
        assert!(window.source < self.sources.len(), "unknown source {}", window.source);
        assert_eq!(window.positions.len(), n_agents * n_frames * 2, "positions must be [n_agents, n_frames, 2]");
        match (&mut self.agent_types, window.agent_types) {
            (Some(all), Some(types)) => {
                assert_eq!(types.len(), n_agents, "agent_types must be [n_agents]");
                all.extend_from_slice(types);
            }
            (None, None) => {}
            _ => panic!("agent_types given for a set without them, or missing for a set with them"),
        }
        match (&mut self.groups, window.groups) {
            (Some(all), Some(groups)) => {
                assert_eq!(groups.len(), n_agents * n_frames, "groups must be [n_agents, n_frames]");
                all.extend_from_slice(groups);
            }
            (None, None) => {}
            _ => panic!("groups given for a set without them, or missing for a set with them"),
        }
        self.windows.push(WindowMeta {
            source: u32::try_from(window.source).expect("fewer than 2^32 sources"),
            start_frame: window.start_frame,
            frame_step: window.frame_step,
            agent_start: self.agent_ids.len(),
            n_agents,
            n_visible_at_last_obs: window.n_visible_at_last_obs,
        });
        self.agent_ids.extend_from_slice(window.agent_ids);
        self.positions.extend_from_slice(window.positions);
    }

    /// The protocol all windows follow.
    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.windows.len()
    }

    /// Whether the set has no window.
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    /// Total agents over all windows (an agent in two windows counts twice).
    #[cfg(test)]
    pub fn n_agents_total(&self) -> usize {
        self.agent_ids.len()
    }

    /// The largest agent count of any window (0 for an empty set).
    pub fn max_agents(&self) -> usize {
        self.windows.iter().map(|w| w.n_agents).max().unwrap_or(0)
    }

    /// Whether windows carry agent types.
    pub fn has_agent_types(&self) -> bool {
        self.agent_types.is_some()
    }

    /// Whether windows carry ground-truth groups.
    pub fn has_groups(&self) -> bool {
        self.groups.is_some()
    }

    /// Which optional per-agent fields the set carries.
    pub fn extras(&self) -> Extras {
        match (self.agent_types.is_some(), self.groups.is_some()) {
            (true, _) => Extras::AgentTypes,
            (false, true) => Extras::Groups,
            (false, false) => Extras::None,
        }
    }

    /// The source names, in the order they were added.
    pub fn sources(&self) -> &[String] {
        &self.sources
    }

    /// Window `index`.
    ///
    /// # Panics
    /// If `index` is out of range.
    pub fn window(&self, index: usize) -> WindowRef<'_> {
        let meta = self.windows[index];
        let n_frames = self.protocol.n_frames();
        let agents = meta.agent_start..meta.agent_start + meta.n_agents;
        WindowRef {
            source: &self.sources[meta.source as usize],
            start_frame: meta.start_frame,
            frame_step: meta.frame_step,
            agent_ids: &self.agent_ids[agents.clone()],
            positions: &self.positions[agents.start * n_frames * 2..agents.end * n_frames * 2],
            agent_types: self.agent_types.as_deref().map(|types| &types[agents.clone()]),
            groups: self.groups.as_deref().map(|groups| &groups[agents.start * n_frames..agents.end * n_frames]),
            n_visible_at_last_obs: meta.n_visible_at_last_obs,
        }
    }

    /// All windows in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = WindowRef<'_>> + '_ {
        (0..self.len()).map(|index| self.window(index))
    }

    /// Indices of the windows `rule` calls difficult.
    pub fn difficult_indices(&self, rule: &DifficultRule) -> Vec<usize> {
        self.windows
            .iter()
            .enumerate()
            .filter(|(_, meta)| rule.is_difficult(meta.n_agents, meta.n_visible_at_last_obs))
            .map(|(index, _)| index)
            .collect()
    }

    /// A new set holding the windows at `indices`, in that order, with all sources.
    pub fn select(&self, indices: &[usize]) -> Self {
        let extras = match (&self.agent_types, &self.groups) {
            (Some(_), _) => Extras::AgentTypes,
            (None, Some(_)) => Extras::Groups,
            (None, None) => Extras::None,
        };
        let mut out = Self::new(self.protocol, extras);
        out.sources.clone_from(&self.sources);
        for &index in indices {
            let window = self.window(index);
            out.push(NewWindow {
                source: self.windows[index].source as usize,
                start_frame: window.start_frame,
                frame_step: window.frame_step,
                agent_ids: window.agent_ids,
                positions: window.positions,
                agent_types: window.agent_types,
                groups: window.groups,
                n_visible_at_last_obs: window.n_visible_at_last_obs,
            });
        }
        out
    }

    /// Sets the seconds between window frames, once a loader knows them.
    pub(crate) fn set_dt(&mut self, dt: f64) {
        self.protocol.dt = dt;
    }

    /// Moves `agent` to the end of every window's agent order where it occurs
    /// (NBA puts the ball last, as GroupNet's arrays do).
    pub(crate) fn move_agent_last(&mut self, agent: i64) {
        let n_frames = self.protocol.n_frames();
        for meta in &self.windows {
            let ids = &mut self.agent_ids[meta.agent_start..meta.agent_start + meta.n_agents];
            let Some(pos) = ids.iter().position(|&id| id == agent) else {
                continue;
            };
            ids[pos..].rotate_left(1);
            let start = (meta.agent_start + pos) * n_frames;
            let end = (meta.agent_start + meta.n_agents) * n_frames;
            self.positions[start * 2..end * 2].rotate_left(n_frames * 2);
            if let Some(types) = &mut self.agent_types {
                types[meta.agent_start + pos..meta.agent_start + meta.n_agents].rotate_left(1);
            }
            if let Some(groups) = &mut self.groups {
                groups[start..end].rotate_left(n_frames);
            }
        }
    }
}

/// How windows are cut from a [`FrameTable`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct WindowSpec {
    /// Observed frames.
    pub obs_len: usize,
    /// Predicted frames.
    pub pred_len: usize,
    /// Source frame ids between consecutive window frames.
    pub frame_step: i64,
    /// A window starts at every `stride`-th distinct frame id of the source.
    pub stride: usize,
    /// Windows with fewer complete agents are dropped.
    pub min_agents: usize,
}

/// The rows of one source, grouped by frame and sorted by (frame, agent).
#[derive(Debug, Default)]
pub(crate) struct FrameTable {
    rows: Vec<Row>,
    sorted: bool,
}

#[derive(Debug, Clone, Copy)]
struct Row {
    frame: i64,
    agent: i64,
    x: f32,
    y: f32,
    extra: i64,
    line: usize,
}

impl FrameTable {
    /// Adds a row. `extra` is the group id (synthetic) or the type code (NBA);
    /// `line` is where it was read, for error messages.
    pub fn push(&mut self, frame: i64, agent: i64, xy: [f32; 2], extra: i64, line: usize) {
        self.rows.push(Row { frame, agent, x: xy[0], y: xy[1], extra, line });
        self.sorted = false;
    }

    /// Sorts by (frame, agent) and rejects a repeated (frame, agent) pair.
    fn sort(&mut self, path: &Path) -> Result<(), DataError> {
        if !self.sorted {
            self.rows.sort_by_key(|row| (row.frame, row.agent));
            self.sorted = true;
        }
        for pair in self.rows.windows(2) {
            if pair[0].frame == pair[1].frame && pair[0].agent == pair[1].agent {
                return Err(DataError::parse(
                    path,
                    pair[1].line.max(pair[0].line),
                    format!("agent {} appears twice in frame {}", pair[1].agent, pair[1].frame),
                ));
            }
        }
        Ok(())
    }

    /// The frame step of the source, derived from the data: the most common
    /// difference between consecutive frame ids of one agent (ties go to the
    /// smaller step). `None` when no agent has two rows.
    ///
    /// This is what makes the two biwi_eth releases (step 6 and step 10) both load
    /// at 0.4 s per window frame: the step is never assumed.
    pub fn derive_frame_step(&mut self, path: &Path) -> Result<Option<i64>, DataError> {
        self.sort(path)?;
        let mut last_frame: std::collections::HashMap<i64, i64> = std::collections::HashMap::new();
        let mut counts: std::collections::BTreeMap<i64, usize> = std::collections::BTreeMap::new();
        for row in &self.rows {
            if let Some(previous) = last_frame.insert(row.agent, row.frame) {
                *counts.entry(row.frame - previous).or_default() += 1;
            }
        }
        // BTreeMap iterates steps in increasing order, so `max_by_key` keeping the
        // last maximum would prefer larger steps; compare (count, Reverse(step)).
        Ok(counts.into_iter().max_by_key(|&(step, count)| (count, std::cmp::Reverse(step))).map(|(step, _)| step))
    }

    /// Cuts the windows of this source into `out`, as source `source`.
    ///
    /// A window starts at every `spec.stride`-th distinct frame id `f0` and covers
    /// `f0 + k * spec.frame_step` for `k < obs_len + pred_len`; it keeps the agents
    /// with a row in every one of those frames, ordered by agent id, and is kept
    /// when at least `spec.min_agents` remain. Returns the number of windows added.
    pub fn extract_windows(
        &mut self,
        path: &Path,
        spec: &WindowSpec,
        source: usize,
        out: &mut WindowSet,
    ) -> Result<usize, DataError> {
        self.sort(path)?;
        let n_frames = spec.obs_len + spec.pred_len;
        assert_eq!(n_frames, out.protocol.n_frames(), "spec and set disagree on the window length");
        assert!(0 < spec.frame_step && 0 < spec.stride && 0 < n_frames, "degenerate window spec");
        let frames = Frames::of(&self.rows);
        let extras = out.extras();
        let mut scratch = Scratch::default();
        let mut added = 0;
        for start in (0..frames.ids.len()).step_by(spec.stride) {
            if !frames.window(start, spec.frame_step, n_frames, &mut scratch.frames) {
                continue;
            }
            if !frames.agents_in_all(&mut scratch, spec.min_agents.max(1)) {
                continue;
            }
            frames.gather(&mut scratch, n_frames, extras);
            out.push(NewWindow {
                source,
                start_frame: frames.ids[start],
                frame_step: spec.frame_step,
                agent_ids: &scratch.candidates,
                positions: &scratch.positions,
                agent_types: (extras == Extras::AgentTypes).then_some(scratch.types.as_slice()),
                groups: (extras == Extras::Groups).then_some(scratch.groups.as_slice()),
                n_visible_at_last_obs: frames.rows(scratch.frames[spec.obs_len.max(1) - 1]).len(),
            });
            added += 1;
        }
        Ok(added)
    }
}

/// The distinct frames of a sorted source and the row range of each.
struct Frames<'a> {
    rows: &'a [Row],
    /// Distinct frame ids, increasing.
    ids: Vec<i64>,
    /// Where each frame's rows start, and the end of the last.
    starts: Vec<usize>,
}

/// Buffers reused across the windows of a source.
#[derive(Default)]
struct Scratch {
    /// The window's frames, as indices into [`Frames::ids`].
    frames: Vec<usize>,
    /// The agents present in all of them, by id.
    candidates: Vec<i64>,
    kept: Vec<i64>,
    /// `[agents, frames, 2]`.
    positions: Vec<f32>,
    types: Vec<AgentType>,
    /// `[agents, frames]`.
    groups: Vec<i64>,
}

impl<'a> Frames<'a> {
    fn of(rows: &'a [Row]) -> Self {
        let (mut ids, mut starts) = (Vec::new(), Vec::new());
        for (index, row) in rows.iter().enumerate() {
            if ids.last() != Some(&row.frame) {
                ids.push(row.frame);
                starts.push(index);
            }
        }
        starts.push(rows.len());
        Self { rows, ids, starts }
    }

    /// The rows of frame `index`, sorted by agent.
    fn rows(&self, index: usize) -> &'a [Row] {
        &self.rows[self.starts[index]..self.starts[index + 1]]
    }

    /// Fills `out` with the frames of the window starting at frame `start`, one every
    /// `step` frame ids; false when one of them is missing.
    fn window(&self, start: usize, step: i64, n_frames: usize, out: &mut Vec<usize>) -> bool {
        out.clear();
        let f0 = self.ids[start];
        for k in 0..n_frames {
            match self.ids[start..].binary_search(&(f0 + step * k as i64)) {
                Ok(offset) => out.push(start + offset),
                Err(_) => return false,
            }
        }
        true
    }

    /// Intersects the (sorted) agent lists of the window's frames into
    /// `scratch.candidates`; false when fewer than `min_agents` are in all of them.
    fn agents_in_all(&self, scratch: &mut Scratch, min_agents: usize) -> bool {
        let Scratch { frames, candidates, kept, .. } = scratch;
        candidates.clear();
        candidates.extend(self.rows(frames[0]).iter().map(|row| row.agent));
        for &frame in &frames[1..] {
            kept.clear();
            let rows = self.rows(frame);
            let mut cursor = 0;
            for &agent in candidates.iter() {
                while cursor < rows.len() && rows[cursor].agent < agent {
                    cursor += 1;
                }
                if cursor < rows.len() && rows[cursor].agent == agent {
                    kept.push(agent);
                }
            }
            std::mem::swap(candidates, kept);
            if candidates.len() < min_agents {
                return false;
            }
        }
        min_agents <= candidates.len()
    }

    /// Gathers the candidates' positions `[n_agents, n_frames, 2]` (and the extras)
    /// agent by agent.
    fn gather(&self, scratch: &mut Scratch, n_frames: usize, extras: Extras) {
        let Scratch { frames, candidates, positions, types, groups, .. } = scratch;
        positions.clear();
        positions.resize(candidates.len() * n_frames * 2, 0.0);
        types.clear();
        groups.clear();
        let (with_types, with_groups) = (extras == Extras::AgentTypes, extras == Extras::Groups);
        groups.resize(if with_groups { candidates.len() * n_frames } else { 0 }, 0);
        for (k, &frame) in frames.iter().enumerate() {
            let rows = self.rows(frame);
            let mut cursor = 0;
            for (agent_index, &agent) in candidates.iter().enumerate() {
                while rows[cursor].agent < agent {
                    cursor += 1;
                }
                let row = rows[cursor];
                let at = agent_index * n_frames + k;
                positions[at * 2] = row.x;
                positions[at * 2 + 1] = row.y;
                if with_groups {
                    groups[at] = row.extra;
                }
                if with_types && k == 0 {
                    types.push(match row.extra == AgentType::Ball.code() {
                        true => AgentType::Ball,
                        false => AgentType::Player,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PATH: &str = "test.txt";

    fn protocol(obs_len: usize, pred_len: usize) -> Protocol {
        Protocol { obs_len, pred_len, dt: 0.4, unit: Unit::Metres }
    }

    /// Rows `(frame, agent)` at position `(frame, agent)`, cut with `spec`.
    fn check(rows: &[(i64, i64)], spec: WindowSpec) -> WindowSet {
        let mut table = FrameTable::default();
        for (line, &(frame, agent)) in rows.iter().enumerate() {
            table.push(frame, agent, [frame as f32, agent as f32], agent * 100, line + 1);
        }
        let mut set = WindowSet::new(protocol(spec.obs_len, spec.pred_len), Extras::Groups);
        let source = set.add_source("s");
        table.extract_windows(Path::new(PATH), &spec, source, &mut set).expect("valid table");
        set
    }

    fn spec(frame_step: i64, min_agents: usize) -> WindowSpec {
        WindowSpec { obs_len: 2, pred_len: 1, frame_step, stride: 1, min_agents }
    }

    /// Rows of `agent` at `frames`.
    fn track(agent: i64, frames: impl IntoIterator<Item = i64>) -> Vec<(i64, i64)> {
        frames.into_iter().map(|frame| (frame, agent)).collect()
    }

    #[test]
    fn it_keeps_only_agents_present_in_every_frame() {
        let mut rows = track(1, (0..5).map(|i| i * 10));
        rows.extend(track(2, [10, 20, 30, 40]));
        rows.extend(track(3, [0, 20, 30, 40])); // a gap at 10
        let set = check(&rows, spec(10, 1));
        // Starts 0, 10, 20 fit 3 frames; 30 and 40 do not.
        let windows: Vec<(i64, Vec<i64>)> = set.iter().map(|w| (w.start_frame, w.agent_ids.to_vec())).collect();
        assert_eq!(windows, vec![(0, vec![1]), (10, vec![1, 2]), (20, vec![1, 2, 3])]);
        let w = set.window(2);
        // Positions are [n_agents, n_frames, 2] with x = frame, y = agent.
        assert_eq!(&w.positions[..6], &[20.0, 1.0, 30.0, 1.0, 40.0, 1.0]);
        assert_eq!(&w.positions[12..], &[20.0, 3.0, 30.0, 3.0, 40.0, 3.0]);
        assert_eq!(w.groups.expect("set has groups"), &[100, 100, 100, 200, 200, 200, 300, 300, 300]);
    }

    #[test]
    fn it_drops_windows_with_too_few_agents_and_counts_visible_agents() {
        let mut rows = track(1, [0, 10, 20]);
        rows.extend(track(2, [0, 10, 20]));
        rows.extend(track(3, [10])); // visible at the last observed frame only
        let set = check(&rows, spec(10, 2));
        assert_eq!(set.len(), 1);
        assert_eq!(set.window(0).n_agents(), 2);
        assert_eq!(set.window(0).n_visible_at_last_obs, 3);
        assert_eq!(check(&rows, spec(10, 3)).len(), 0);
    }

    #[test]
    fn it_derives_the_frame_step_from_the_tracks() {
        for step in [6, 10] {
            let mut rows = track(1, (0..8).map(|i| 100 + i * step));
            rows.extend(track(2, (3..9).map(|i| 100 + i * step)));
            let mut table = FrameTable::default();
            for (line, &(frame, agent)) in rows.iter().enumerate() {
                table.push(frame, agent, [0.0, 0.0], 0, line + 1);
            }
            assert_eq!(table.derive_frame_step(Path::new(PATH)).expect("no repeats"), Some(step));
            // The same tracks at either step give the same windows.
            let set = check(&rows, spec(step, 1));
            let counts: Vec<usize> = set.iter().map(|w| w.n_agents()).collect();
            assert_eq!(counts, vec![1, 1, 1, 2, 2, 2, 1]);
        }
        let mut lonely = FrameTable::default();
        lonely.push(0, 1, [0.0, 0.0], 0, 1);
        assert_eq!(lonely.derive_frame_step(Path::new(PATH)).expect("no repeats"), None);
    }

    #[test]
    fn it_rejects_an_agent_twice_in_a_frame_naming_the_line() {
        let mut table = FrameTable::default();
        table.push(0, 1, [0.0, 0.0], 0, 1);
        table.push(10, 1, [0.0, 0.0], 0, 2);
        table.push(0, 1, [1.0, 0.0], 0, 3);
        let err = table.derive_frame_step(Path::new(PATH)).expect_err("repeat");
        assert_eq!(err.to_string(), "test.txt:3: agent 1 appears twice in frame 0");
    }

    #[test]
    fn it_starts_windows_every_stride_frames() {
        let rows = track(1, (0..10).map(|i| i * 10));
        let mut strided = spec(10, 1);
        strided.stride = 3;
        let starts: Vec<i64> = check(&rows, strided).iter().map(|w| w.start_frame).collect();
        assert_eq!(starts, vec![0, 30, 60]);
    }

    #[test]
    fn it_moves_an_agent_last_with_its_data() {
        let mut set = WindowSet::new(protocol(1, 1), Extras::AgentTypes);
        let source = set.add_source("clip");
        set.push(NewWindow {
            source,
            start_frame: 0,
            frame_step: 1,
            agent_ids: &[-1, 5, 7],
            positions: &[0.0, 0.0, 0.5, 0.5, 5.0, 5.0, 5.5, 5.5, 7.0, 7.0, 7.5, 7.5],
            agent_types: Some(&[AgentType::Ball, AgentType::Player, AgentType::Player]),
            groups: None,
            n_visible_at_last_obs: 3,
        });
        set.move_agent_last(-1);
        let w = set.window(0);
        assert_eq!(w.agent_ids, &[5, 7, -1]);
        assert_eq!(w.positions, &[5.0, 5.0, 5.5, 5.5, 7.0, 7.0, 7.5, 7.5, 0.0, 0.0, 0.5, 0.5]);
        assert_eq!(w.agent_types.expect("typed"), &[AgentType::Player, AgentType::Player, AgentType::Ball]);
    }

    #[test]
    fn it_selects_difficult_windows_by_either_rule() {
        let mut set = WindowSet::new(protocol(1, 1), Extras::None);
        let source = set.add_source("s");
        for (n_agents, n_visible) in [(9, 9), (3, 9), (3, 8), (9, 12)] {
            let ids: Vec<i64> = (0..n_agents).collect();
            let positions = vec![0.0; n_agents as usize * 4];
            set.push(NewWindow {
                source,
                start_frame: 0,
                frame_step: 1,
                agent_ids: &ids,
                positions: &positions,
                agent_types: None,
                groups: None,
                n_visible_at_last_obs: n_visible,
            });
        }
        let visible = DifficultRule::default();
        let complete = DifficultRule { more_than: 8, count: AgentCount::CompleteInWindow };
        assert_eq!(set.difficult_indices(&visible), vec![0, 1, 3]);
        assert_eq!(set.difficult_indices(&complete), vec![0, 3]);
        assert_eq!(set.select(&[3, 1]).iter().map(|w| w.n_agents()).collect::<Vec<_>>(), vec![9, 3]);
    }

    #[test]
    #[should_panic(expected = "positions must be [n_agents, n_frames, 2]")]
    fn it_refuses_a_window_of_the_wrong_length() {
        let mut set = WindowSet::new(protocol(2, 1), Extras::None);
        let source = set.add_source("s");
        set.push(NewWindow {
            source,
            start_frame: 0,
            frame_step: 1,
            agent_ids: &[1],
            positions: &[0.0; 4],
            agent_types: None,
            groups: None,
            n_visible_at_last_obs: 1,
        });
    }
}
