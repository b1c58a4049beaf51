//! The Stanford Drone Dataset loader: TrajNet's 20-step tracks in pixels, 8 observed / 12 predicted.
//! It implements the SDD benchmark of the paper's Section VI-B (Table III, reported in pixels).
//!
//! Two pixel sources from `sdd/derived/` (see its README):
//! - `trajnet` (default): `trajnet_pixels_{train,test}.csv`, columns
//!   `frame,trackId,x,y,sceneId,metaId`; every `metaId` is one 20-sample track,
//!   12 video frames (0.4 s) apart. A window is the set of tracks of one scene
//!   that cover the same 20 frames (agents keyed by `metaId`), so a window's
//!   agents are the tracks that move at the same time, as in PECNet's pools but
//!   without a distance threshold.
//! - `pecnet`: `pecnet_mart_{train,test}.csv`, columns `scene,agent,t,x,y`:
//!   PECNet's social pools as MART converted them; each pool is one window.
//!
//! Most SDD windows hold a single agent, so the default `min_agents` here is 1.
//! SDD has no val split: val is every `holdout_every`-th train window (the first,
//! the `holdout_every + 1`-th, ...), and train is the rest.

use std::collections::HashMap;
use std::path::Path;

use super::parse::{fields, float, integer, numbered_lines, read_text};
use super::window::{Extras, FrameTable, Protocol, Unit, WindowSet, WindowSpec};
use super::{DataError, Part};

/// Seconds between window frames (12 frames of 30 fps video).
pub const DT: f64 = 0.4;

/// Which pixel CSVs to read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SddSource {
    /// `trajnet_pixels_*.csv`, windows of co-occurring tracks.
    Trajnet,
    /// `pecnet_mart_*.csv`, PECNet's social pools.
    Pecnet,
}

impl SddSource {
    /// Parses the config's `split` value.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "trajnet" => Some(Self::Trajnet),
            "pecnet" => Some(Self::Pecnet),
            _ => None,
        }
    }
}

/// How SDD windows are cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SddOptions {
    /// Which CSVs.
    pub source: SddSource,
    /// Observed frames (8).
    pub obs_len: usize,
    /// Predicted frames (12); `obs_len + pred_len` must not exceed 20.
    pub pred_len: usize,
    /// Fewest agents a window needs (1).
    pub min_agents: usize,
    /// Val is every `holdout_every`-th train window; 0 means no val split.
    pub holdout_every: usize,
}

/// Loads `part` from `dir` (the `sdd` directory).
pub fn load(dir: &Path, part: Part, options: &SddOptions) -> Result<WindowSet, DataError> {
    let file_part = match part {
        Part::Train | Part::Val => "train",
        Part::Test => "test",
    };
    let path = match options.source {
        SddSource::Trajnet => dir.join("derived").join(format!("trajnet_pixels_{file_part}.csv")),
        SddSource::Pecnet => dir.join("derived").join(format!("pecnet_mart_{file_part}.csv")),
    };
    if part == Part::Val && options.holdout_every == 0 {
        return Err(DataError::Config {
            field: "holdout_every",
            message: "SDD has no val split and holdout_every is 0".into(),
        });
    }
    let protocol = Protocol { obs_len: options.obs_len, pred_len: options.pred_len, dt: DT, unit: Unit::Pixels };
    let mut set = WindowSet::new(protocol, Extras::None);
    let (names, mut tables) = match options.source {
        SddSource::Trajnet => read_trajnet(&path)?,
        SddSource::Pecnet => read_pecnet(&path)?,
    };
    for (name, table) in names.into_iter().zip(tables.iter_mut()) {
        let frame_step = match options.source {
            SddSource::Trajnet => table.derive_frame_step(&path)?,
            SddSource::Pecnet => Some(1),
        };
        let Some(frame_step) = frame_step else {
            continue;
        };
        let source = set.add_source(name);
        let spec = WindowSpec {
            obs_len: options.obs_len,
            pred_len: options.pred_len,
            frame_step,
            stride: 1,
            min_agents: options.min_agents,
        };
        table.extract_windows(&path, &spec, source, &mut set)?;
    }
    if set.is_empty() {
        return Err(DataError::format(&path, "no window fits the protocol"));
    }
    Ok(match part {
        Part::Test => set,
        Part::Train => set.select(&holdout(set.len(), options.holdout_every, false)),
        Part::Val => set.select(&holdout(set.len(), options.holdout_every, true)),
    })
}

/// Indices of `0..n` held out (`index % every == 0`) when `held_out`, else the rest.
/// `every == 0` holds out nothing.
pub(crate) fn holdout(n: usize, every: usize, held_out: bool) -> Vec<usize> {
    (0..n).filter(|index| (every != 0 && index % every == 0) == held_out).collect()
}

type Tables = (Vec<String>, Vec<FrameTable>);

fn read_trajnet(path: &Path) -> Result<Tables, DataError> {
    let text = read_text(path)?;
    let mut lines = numbered_lines(&text);
    expect_header(path, lines.next(), "frame,trackId,x,y,sceneId,metaId")?;
    let mut grouped = Grouped::default();
    for (line_no, line) in lines {
        let [frame, _track, x, y, scene, meta] = fields::<6>(path, line_no, line, Some(','))?;
        let frame = integer(path, line_no, "frame", frame)?;
        let x = float(path, line_no, "x", x)?;
        let y = float(path, line_no, "y", y)?;
        let meta = integer(path, line_no, "metaId", meta)?;
        grouped.table(scene).push(frame, meta, [x as f32, y as f32], 0, line_no);
    }
    Ok(grouped.finish())
}

fn read_pecnet(path: &Path) -> Result<Tables, DataError> {
    let text = read_text(path)?;
    let mut lines = numbered_lines(&text);
    expect_header(path, lines.next(), "scene,agent,t,x,y")?;
    let mut grouped = Grouped::default();
    for (line_no, line) in lines {
        let [scene, agent, t, x, y] = fields::<5>(path, line_no, line, Some(','))?;
        let agent = integer(path, line_no, "agent", agent)?;
        let t = integer(path, line_no, "t", t)?;
        let x = float(path, line_no, "x", x)?;
        let y = float(path, line_no, "y", y)?;
        grouped.table(scene).push(t, agent, [x as f32, y as f32], 0, line_no);
    }
    Ok(grouped.finish())
}

fn expect_header(path: &Path, line: Option<(usize, &str)>, header: &str) -> Result<(), DataError> {
    match line {
        Some((_, found)) if found.trim() == header => Ok(()),
        Some((line_no, _)) => Err(DataError::parse(path, line_no, format!("expected the header {header:?}"))),
        None => Err(DataError::format(path, "empty file")),
    }
}

/// Frame tables keyed by scene name, in order of first appearance.
#[derive(Default)]
struct Grouped {
    names: Vec<String>,
    tables: Vec<FrameTable>,
    index: HashMap<String, usize>,
}

impl Grouped {
    fn table(&mut self, scene: &str) -> &mut FrameTable {
        let next = self.names.len();
        let index = *self.index.entry(scene.to_owned()).or_insert(next);
        if index == next {
            self.names.push(scene.to_owned());
            self.tables.push(FrameTable::default());
        }
        &mut self.tables[index]
    }

    fn finish(self) -> Tables {
        (self.names, self.tables)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::data::test_data;

    fn options(source: SddSource) -> SddOptions {
        SddOptions { source, obs_len: 8, pred_len: 12, min_agents: 1, holdout_every: 10 }
    }

    #[test]
    fn it_groups_trajnet_test_tracks_into_windows_in_pixels() {
        let Some(root) = test_data::root_with("sdd") else {
            return;
        };
        let test = load(&root.join("sdd"), Part::Test, &options(SddSource::Trajnet)).expect("SDD loads");
        assert_eq!(test.protocol().unit, Unit::Pixels);
        assert_eq!(test.protocol().n_frames(), 20);
        // 2,829 test tracks (the README) in 1,999 groups of tracks sharing their 20 frames.
        assert_eq!((test.len(), test.n_agents_total(), test.max_agents()), (1_999, 2_829, 14));
        assert_eq!(test.sources().len(), 17);
        assert!(test.iter().all(|w| w.frame_step == 12));
        // The CSV's first row: coupa_0, frame 0, metaId 0 at (1539.5, 578.0) px, then (1484.5, 576.0).
        let first = test.window(0);
        assert_eq!((first.source, first.start_frame, first.agent_ids[0]), ("coupa_0", 0, 0));
        assert_eq!(&first.positions[..4], &[1539.5, 578.0, 1484.5, 576.0]);
    }

    #[test]
    fn it_holds_out_trajnet_train_windows_for_val() {
        let Some(root) = test_data::root_with("sdd") else {
            return;
        };
        let dir = root.join("sdd");
        let train = load(&dir, Part::Train, &options(SddSource::Trajnet)).expect("train loads");
        let val = load(&dir, Part::Val, &options(SddSource::Trajnet)).expect("val loads");
        // 5,401 windows of 8,494 train tracks: every 10th, from the first, is val.
        assert_eq!((train.len(), val.len()), (4_860, 541));
        assert_eq!(train.n_agents_total() + val.n_agents_total(), 8_494);
    }

    #[test]
    fn it_reads_pecnet_pools_as_windows() {
        let Some(root) = test_data::root_with("sdd") else {
            return;
        };
        let test = load(&root.join("sdd"), Part::Test, &options(SddSource::Pecnet)).expect("pools load");
        assert_eq!((test.len(), test.n_agents_total(), test.max_agents()), (1_951, 2_829, 11));
        let first = test.window(0);
        assert_eq!(&first.positions[..4], &[1539.5, 578.0, 1484.5, 576.0]);
    }
}
