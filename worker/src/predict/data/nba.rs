//! The NBA SportVU loader (SocialVAE rebound/score release), resampled to GroupNet's protocol.
//! It implements the NBA benchmark of the paper's Section VI-B (Table III) as closely as this data allows.
//!
//! Files `nba/socialvae/<set>/<part>/*.txt` hold space-separated
//! `frame agent x y group` rows in feet, one file per clip, 11 rows per frame
//! (the ball, id -1, and 10 players), frames 0.12 s apart. Following GroupNet
//! (`MediaBrain-SJTU/GroupNet: data/dataloader_nba.py`) we keep every 3rd frame
//! (0.36 s), observe 5 and predict 10, and scale feet by 28/94 to GroupNet's
//! "metres". Windows start every `stride` raw frames within a clip, never cross
//! clips, and keep the agents present in all 15 frames, players in id order and
//! the ball last, typed with [`AgentType`](crate::predict::data::AgentType).
//!
//! **Not comparable with the paper's Table III number for number**: that table
//! uses GroupNet's `.npy` clips, which could not be obtained (see
//! `shared/data/nba/README.md`). This is SocialVAE's split by clip, and its
//! score train set here is a 1-in-10 subset. The rebound clips are mostly too
//! short (median 23 raw frames) for a 15-frame window at every 3rd frame, so the
//! default set is `score`. There is no val split: val is every
//! `holdout_every`-th train clip in name order, and train is the other clips.
//!
//! Window counts with the defaults (score, stride 3): train 4,937 / val 536 from
//! the 298 train clips (holdout every 10th), test 14,373 from 744 clips.

use std::path::{Path, PathBuf};

use super::parse::{fields, float, integer, list_files, numbered_lines, read_text};
use super::window::{AgentType, Extras, FrameTable, Protocol, Unit, WindowSet, WindowSpec};
use super::{DataError, Part};

/// Seconds between the release's raw frames.
pub const RAW_DT: f64 = 0.12;

/// GroupNet's scale from feet to its "metres": the 94 ft court is 28 units long.
pub const FEET_TO_GROUPNET_METRES: f64 = 28.0 / 94.0;

/// The agent id of the ball in the SocialVAE files.
pub const BALL_ID: i64 = -1;

/// How NBA windows are cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NbaOptions<'a> {
    /// `score` or `rebound`.
    pub set: &'a str,
    /// Observed frames after subsampling (5).
    pub obs_len: usize,
    /// Predicted frames after subsampling (10).
    pub pred_len: usize,
    /// Keep every `subsample`-th raw frame (3).
    pub subsample: usize,
    /// A window starts every `stride` raw frames (3).
    pub stride: usize,
    /// Fewest complete agents a window needs (1).
    pub min_agents: usize,
    /// Multiplies the feet coordinates (28/94).
    pub scale: f64,
    /// Val is every `holdout_every`-th train clip; 0 means no val split.
    pub holdout_every: usize,
}

/// Loads `part` of the NBA set from `dir` (the `nba` directory).
///
/// Sources are clips, named by file stem.
pub fn load(dir: &Path, part: Part, options: &NbaOptions<'_>) -> Result<WindowSet, DataError> {
    if !matches!(options.set, "score" | "rebound") {
        return Err(DataError::Config {
            field: "split",
            message: format!("unknown NBA set {:?}; expected score or rebound", options.set),
        });
    }
    if part == Part::Val && options.holdout_every == 0 {
        return Err(DataError::Config {
            field: "holdout_every",
            message: "NBA has no val split and holdout_every is 0".into(),
        });
    }
    let set_dir = dir.join("socialvae").join(options.set);
    let part_dir = match part {
        Part::Test => set_dir.join("test"),
        Part::Train | Part::Val => train_dir(&set_dir),
    };
    let files = list_files(&part_dir, ".txt", "NBA clip directory")?;
    if files.is_empty() {
        return Err(DataError::Missing { path: part_dir, what: "NBA .txt clips".into() });
    }
    let files: Vec<&PathBuf> = match part {
        Part::Test => files.iter().collect(),
        Part::Train | Part::Val => {
            let held_out = part == Part::Val;
            super::sdd::holdout(files.len(), options.holdout_every, held_out).into_iter().map(|i| &files[i]).collect()
        }
    };
    let protocol = Protocol {
        obs_len: options.obs_len,
        pred_len: options.pred_len,
        dt: RAW_DT * options.subsample as f64,
        unit: Unit::Metres,
    };
    let mut set = WindowSet::new(protocol, Extras::AgentTypes);
    for path in files {
        let mut table = read_clip(path, options.scale)?;
        let Some(raw_step) = table.derive_frame_step(path)? else {
            return Err(DataError::format(path, "no agent has two rows, so no frame step can be derived"));
        };
        let stem = path.file_stem().and_then(|stem| stem.to_str()).unwrap_or("?");
        let source = set.add_source(stem);
        let spec = WindowSpec {
            obs_len: options.obs_len,
            pred_len: options.pred_len,
            frame_step: raw_step * options.subsample as i64,
            stride: options.stride,
            min_agents: options.min_agents,
        };
        table.extract_windows(path, &spec, source, &mut set)?;
    }
    set.move_agent_last(BALL_ID);
    Ok(set)
}

/// `train/` where the full upstream folder is present, else this release's `train_subset/`.
fn train_dir(set_dir: &Path) -> PathBuf {
    let full = set_dir.join("train");
    match full.is_dir() {
        true => full,
        false => set_dir.join("train_subset"),
    }
}

fn read_clip(path: &Path, scale: f64) -> Result<FrameTable, DataError> {
    let text = read_text(path)?;
    let mut table = FrameTable::default();
    for (line_no, line) in numbered_lines(&text) {
        let [frame, agent, x, y, group] = fields::<5>(path, line_no, line, None)?;
        let frame = integer(path, line_no, "frame", frame)?;
        let agent = integer(path, line_no, "agent id", agent)?;
        let x = float(path, line_no, "x", x)? * scale;
        let y = float(path, line_no, "y", y)? * scale;
        let agent_type = match group {
            "BALL" => AgentType::Ball,
            "PLAYER" => AgentType::Player,
            _ => return Err(DataError::parse(path, line_no, "group must be BALL or PLAYER".to_owned())),
        };
        table.push(frame, agent, [x as f32, y as f32], agent_type.code(), line_no);
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::data::test_data;

    const OPTIONS: NbaOptions<'static> = NbaOptions {
        set: "score",
        obs_len: 5,
        pred_len: 10,
        subsample: 3,
        stride: 3,
        min_agents: 1,
        scale: FEET_TO_GROUPNET_METRES,
        holdout_every: 10,
    };

    #[test]
    fn it_loads_score_test_in_the_documented_shape() {
        let Some(root) = test_data::root_with("nba") else {
            return;
        };
        let test = load(&root.join("nba"), Part::Test, &OPTIONS).expect("NBA loads");
        assert_eq!(test.len(), 14_373);
        assert_eq!(test.sources().len(), 744);
        assert!((test.protocol().dt - 0.36).abs() < 1e-12);
        assert_eq!(test.protocol().unit, Unit::Metres);
        assert_eq!(test.max_agents(), 11);
        for w in test.iter() {
            assert_eq!(w.n_agents(), 11);
            assert_eq!(w.positions.len(), 11 * 15 * 2);
            assert_eq!(w.frame_step, 36, "every 3rd frame of 12 frame ids");
            assert_eq!(w.agent_ids[10], BALL_ID);
            let types = w.agent_types.expect("NBA has types");
            assert!(types[..10].iter().all(|&t| t == AgentType::Player) && types[10] == AgentType::Ball);
            assert!(w.positions.iter().all(|&v| (-1.0..=30.0).contains(&v)), "court is 28 x 15 units");
        }
        // The first window's ball, frame by frame, is the file's ball row x 28/94.
        let first = test.window(0);
        let path = root.join("nba/socialvae/score/test").join(format!("{}.txt", first.source));
        let text = std::fs::read_to_string(&path).expect("readable");
        let ball: Vec<(f64, f64)> = text
            .lines()
            .filter(|line| line.ends_with("BALL"))
            .map(|line| {
                let v: Vec<&str> = line.split_whitespace().collect();
                (v[2].parse().expect("x"), v[3].parse().expect("y"))
            })
            .collect();
        for t in 0..15 {
            let (x, y) = ball[t * 3];
            let at = (10 * 15 + t) * 2;
            assert_eq!(first.positions[at], (x * FEET_TO_GROUPNET_METRES) as f32);
            assert_eq!(first.positions[at + 1], (y * FEET_TO_GROUPNET_METRES) as f32);
        }
    }

    #[test]
    fn it_holds_out_every_tenth_train_clip_for_val() {
        let Some(root) = test_data::root_with("nba") else {
            return;
        };
        let dir = root.join("nba");
        let train = load(&dir, Part::Train, &OPTIONS).expect("train loads");
        let val = load(&dir, Part::Val, &OPTIONS).expect("val loads");
        assert_eq!((train.len(), val.len()), (4_937, 536));
        assert_eq!((train.sources().len(), val.sources().len()), (268, 30));
        assert!(train.sources().iter().all(|clip| !val.sources().contains(clip)));
        let no_val = NbaOptions { holdout_every: 0, ..OPTIONS };
        let err = load(&dir, Part::Val, &no_val).expect_err("no val split");
        assert_eq!(err.to_string(), "dataset.holdout_every: NBA has no val split and holdout_every is 0");
    }
}
