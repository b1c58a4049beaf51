//! The ETH-UCY loader: Social-GAN's leave-one-scene-out layout, 8 observed / 12 predicted.
//! It implements the ETH-UCY benchmark of the paper's Section VI-B (Tables I and II).
//!
//! `eth_ucy/<scene>/<part>/*.txt` hold tab-separated `frame ped x y` rows in metres
//! (frame and ped sometimes written as floats). Each file is a source of its own:
//! windows of 20 frames at 0.4 s, stride 1, keep the pedestrians present in all
//! 20 frames and need at least 2 of them (`InhwanBae/EigenTrajectory:
//! utils/dataloader.py`). The frame step is derived from each file (the most
//! common gap between one pedestrian's consecutive frames), never assumed, so the
//! step-6 and step-10 releases of biwi_eth give the same 0.4 s windows.
//!
//! Window counts with the defaults (8 / 12, stride 1, at least 2 agents), and the
//! difficult test windows (more than 8 pedestrians): "visible" counts every
//! pedestrian with a row at the last observed frame (the default rule), "complete"
//! only the ones present in all 20 frames. Checked by this module's tests against
//! the data in `shared/data/eth_ucy` and against an independent Python count in
//! Social-GAN's index-based style.
//!
//! | scene | train | val | test | difficult test (visible) | difficult test (complete) |
//! |---|---|---|---|---|---|
//! | eth   | 2,785 | 660 |  70 |  24 |   0 |
//! | hotel | 2,594 | 621 | 301 | 153 |   0 |
//! | univ  | 2,076 | 530 | 947 | 947 | 907 |
//! | zara1 | 2,322 | 605 | 602 | 132 |  28 |
//! | zara2 | 2,112 | 501 | 921 | 623 | 214 |

use std::path::Path;

use super::parse::{fields, float, integer, list_files, numbered_lines, read_text};
use super::window::{Extras, FrameTable, Protocol, Unit, WindowSet, WindowSpec};
use super::{DataError, Part};

/// The five leave-one-out scenes, in the paper's table order.
pub const SCENES: [&str; 5] = ["eth", "hotel", "univ", "zara1", "zara2"];

/// Seconds between window frames (2.5 Hz).
pub const DT: f64 = 0.4;

/// How ETH-UCY windows are cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EthUcyOptions {
    /// Observed frames (8).
    pub obs_len: usize,
    /// Predicted frames (12).
    pub pred_len: usize,
    /// A window starts at every `stride`-th distinct frame of a file (1).
    pub stride: usize,
    /// Fewest complete pedestrians a window needs (2).
    pub min_agents: usize,
}

/// Loads `part` of leave-one-out scene `scene` from `dir` (the `eth_ucy` directory).
///
/// Sources are the part's files in name order, named by file stem.
pub fn load(dir: &Path, scene: &str, part: Part, options: &EthUcyOptions) -> Result<WindowSet, DataError> {
    if !SCENES.contains(&scene) {
        return Err(DataError::Config {
            field: "split",
            message: format!("unknown ETH-UCY scene {scene:?}; expected one of {}", SCENES.join(", ")),
        });
    }
    let part_dir = dir.join(scene).join(part.name());
    let files = list_files(&part_dir, ".txt", "ETH-UCY split directory")?;
    if files.is_empty() {
        return Err(DataError::Missing { path: part_dir, what: "ETH-UCY .txt files".into() });
    }
    let protocol = Protocol { obs_len: options.obs_len, pred_len: options.pred_len, dt: DT, unit: Unit::Metres };
    let mut set = WindowSet::new(protocol, Extras::None);
    for path in &files {
        let mut table = read_file(path)?;
        let Some(frame_step) = table.derive_frame_step(path)? else {
            return Err(DataError::format(path, "no pedestrian has two rows, so no frame step can be derived"));
        };
        let stem = path.file_stem().and_then(|stem| stem.to_str()).unwrap_or("?");
        let source = set.add_source(stem);
        let spec = WindowSpec {
            obs_len: options.obs_len,
            pred_len: options.pred_len,
            frame_step,
            stride: options.stride,
            min_agents: options.min_agents,
        };
        table.extract_windows(path, &spec, source, &mut set)?;
    }
    Ok(set)
}

fn read_file(path: &Path) -> Result<FrameTable, DataError> {
    let text = read_text(path)?;
    let mut table = FrameTable::default();
    for (line_no, line) in numbered_lines(&text) {
        let [frame, ped, x, y] = fields::<4>(path, line_no, line, None)?;
        let frame = integer(path, line_no, "frame", frame)?;
        let ped = integer(path, line_no, "pedestrian id", ped)?;
        let x = float(path, line_no, "x", x)?;
        let y = float(path, line_no, "y", y)?;
        table.push(frame, ped, [x as f32, y as f32], 0, line_no);
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::data::test_data;
    use crate::predict::data::{AgentCount, DifficultRule};

    const OPTIONS: EthUcyOptions = EthUcyOptions { obs_len: 8, pred_len: 12, stride: 1, min_agents: 2 };

    /// Counts (train, val, test, difficult visible, difficult complete) for `scene`.
    fn check(scene: &str, expect: [usize; 5]) {
        let Some(root) = test_data::root_with("eth_ucy") else {
            return;
        };
        let dir = root.join("eth_ucy");
        let load_part = |part| load(&dir, scene, part, &OPTIONS).expect("ETH-UCY loads");
        let (train, val, test) = (load_part(Part::Train), load_part(Part::Val), load_part(Part::Test));
        let visible = DifficultRule::default();
        let complete = DifficultRule { more_than: 8, count: AgentCount::CompleteInWindow };
        let got = [
            train.len(),
            val.len(),
            test.len(),
            test.difficult_indices(&visible).len(),
            test.difficult_indices(&complete).len(),
        ];
        assert_eq!(got, expect, "{scene}: train, val, test, difficult (visible), difficult (complete)");
        for set in [&train, &val, &test] {
            assert_eq!(set.protocol().n_frames(), 20);
            assert!(set.iter().all(|w| 2 <= w.n_agents() && w.n_agents() <= w.n_visible_at_last_obs));
            assert!(set.iter().all(|w| w.frame_step == 10), "every file here has frame step 10");
        }
    }

    #[test]
    fn it_counts_eth_windows() {
        check("eth", [2785, 660, 70, 24, 0]);
    }

    #[test]
    fn it_counts_hotel_windows() {
        check("hotel", [2594, 621, 301, 153, 0]);
    }

    #[test]
    fn it_counts_univ_windows() {
        check("univ", [2076, 530, 947, 947, 907]);
    }

    #[test]
    fn it_counts_zara1_windows() {
        check("zara1", [2322, 605, 602, 132, 28]);
    }

    #[test]
    fn it_counts_zara2_windows() {
        check("zara2", [2112, 501, 921, 623, 214]);
    }

    #[test]
    fn it_reads_the_first_eth_test_window_as_written() {
        let Some(root) = test_data::root_with("eth_ucy") else {
            return;
        };
        let test = load(&root.join("eth_ucy"), "eth", Part::Test, &OPTIONS).expect("loads");
        let first = test.window(0);
        assert_eq!(first.source, "biwi_eth");
        // Re-read the file independently and compare the first agent's track.
        let text = std::fs::read_to_string(root.join("eth_ucy/eth/test/biwi_eth.txt")).expect("readable");
        let agent = first.agent_ids[0];
        let mut track: Vec<(i64, f32, f32)> = text
            .lines()
            .filter_map(|line| {
                let v: Vec<f64> = line.split_whitespace().map(|f| f.parse().expect("number")).collect();
                (v[1] as i64 == agent).then_some((v[0] as i64, v[2] as f32, v[3] as f32))
            })
            .filter(|&(frame, _, _)| first.start_frame <= frame && frame < first.start_frame + 200)
            .collect();
        track.sort_by_key(|&(frame, _, _)| frame);
        assert_eq!(track.len(), 20);
        for (t, &(_, x, y)) in track.iter().enumerate() {
            assert_eq!((first.positions[t * 2], first.positions[t * 2 + 1]), (x, y), "frame {t}");
        }
    }

    #[test]
    fn it_rejects_an_unknown_scene_and_a_missing_part() {
        let err = load(Path::new("/nonexistent"), "eht", Part::Test, &OPTIONS).expect_err("unknown");
        assert!(err.to_string().starts_with("dataset.split: unknown ETH-UCY scene \"eht\""), "{err}");
        let err = load(Path::new("/nonexistent/eth_ucy"), "eth", Part::Test, &OPTIONS).expect_err("missing");
        assert_eq!(err.to_string(), "dataset not found: /nonexistent/eth_ucy/eth/test (ETH-UCY split directory)");
    }

    #[test]
    fn it_names_the_file_and_line_of_a_bad_row() {
        let dir = std::env::temp_dir().join(format!("relnav-eth-bad-{}", std::process::id()));
        let test_dir = dir.join("eth/test");
        std::fs::create_dir_all(&test_dir).expect("temp dir");
        let file = test_dir.join("bad.txt");
        std::fs::write(&file, "0.0\t1.0\t1.5\t2.5\n10.0\t1.0\tnan\t2.5\n").expect("write");
        let err = load(&dir, "eth", Part::Test, &OPTIONS).expect_err("bad row");
        assert_eq!(err.to_string(), format!("{}:2: x is not finite", file.display()));
        std::fs::write(&file, "0.5\t1.0\t1.5\t2.5\n").expect("write");
        let err = load(&dir, "eth", Part::Test, &OPTIONS).expect_err("fractional frame");
        assert_eq!(err.to_string(), format!("{}:1: frame is not an integer", file.display()));
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
