//! The loader of the crowd simulator's synthetic group datasets, with ground-truth groups.
//! It implements the synthetic benchmark of the paper's Section VI-A/VI-B (Fig. 8).
//!
//! Format `relnav-crowd v1` (fixed; `crowd.dataset` writes it): a directory with one
//! UTF-8 file per part, `train.tsv`, `val.tsv`, `test.tsv`. Line 1 is
//! `# relnav-crowd v1 dt=<seconds between frames>`; every further non-blank line is
//! a tab-separated row `case frame agent x y group` (integers except `x` and `y`,
//! which are metres), sorted by case, then frame, then agent. Each case is a scene
//! of its own: windows never cross cases. `group` is the ground-truth group id of
//! the agent at that frame and is carried per agent and frame into the windows.

use std::path::Path;

use super::parse::{fields, float, integer, numbered_lines, read_text};
use super::window::{Extras, FrameTable, Protocol, Unit, WindowSet, WindowSpec};
use super::{DataError, Part};

/// The first line's fixed prefix, before the `dt` value.
pub const HEADER_PREFIX: &str = "# relnav-crowd v1 dt=";

/// How synthetic windows are cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyntheticOptions {
    /// Observed frames (8).
    pub obs_len: usize,
    /// Predicted frames (12).
    pub pred_len: usize,
    /// A window starts at every `stride`-th distinct frame of a case (1).
    pub stride: usize,
    /// Fewest complete agents a window needs (2).
    pub min_agents: usize,
}

/// Loads `part` from `dir`, the dataset directory holding the three `.tsv` files.
///
/// Sources are cases, named `case <id>`. The window frame step is derived from
/// each case (the most common gap between one agent's frames) and must be the
/// same in all cases; the protocol's `dt` is the header's `dt` times that step.
pub fn load(dir: &Path, part: Part, options: &SyntheticOptions) -> Result<WindowSet, DataError> {
    if !dir.is_dir() {
        return Err(DataError::Missing { path: dir.to_owned(), what: "synthetic dataset directory".into() });
    }
    let path = dir.join(format!("{}.tsv", part.name()));
    let text = read_text(&path)?;
    let header_dt = parse_header(&path, text.lines().next())?;

    let protocol = Protocol { obs_len: options.obs_len, pred_len: options.pred_len, dt: header_dt, unit: Unit::Metres };
    let mut set = WindowSet::new(protocol, Extras::Groups);
    let mut current: Option<(i64, FrameTable)> = None;
    let mut last_key: Option<(i64, i64, i64)> = None;
    let mut common_step: Option<i64> = None;
    for (line_no, line) in numbered_lines(&text).filter(|&(line_no, _)| line_no != 1) {
        let [case, frame, agent, x, y, group] = fields::<6>(&path, line_no, line, Some('\t'))?;
        let case = integer(&path, line_no, "case", case)?;
        let frame = integer(&path, line_no, "frame", frame)?;
        let agent = integer(&path, line_no, "agent", agent)?;
        let x = float(&path, line_no, "x", x)?;
        let y = float(&path, line_no, "y", y)?;
        let group = integer(&path, line_no, "group", group)?;
        let key = (case, frame, agent);
        if let Some(previous) = last_key
            && key <= previous
        {
            return Err(DataError::parse(
                &path,
                line_no,
                format!(
                    "rows must be sorted by case, frame, agent without repeats; (case {case}, frame {frame}, agent {agent}) follows (case {}, frame {}, agent {})",
                    previous.0, previous.1, previous.2
                ),
            ));
        }
        last_key = Some(key);
        if current.as_ref().is_some_and(|(id, _)| *id != case)
            && let Some((id, table)) = current.take()
        {
            finish_case(&path, id, table, options, &mut common_step, &mut set)?;
        }
        let (_, table) = current.get_or_insert_with(|| (case, FrameTable::default()));
        table.push(frame, agent, [x as f32, y as f32], group, line_no);
    }
    if let Some((id, table)) = current.take() {
        finish_case(&path, id, table, options, &mut common_step, &mut set)?;
    }
    set.set_dt(header_dt * common_step.unwrap_or(1) as f64);
    Ok(set)
}

fn parse_header(path: &Path, first: Option<&str>) -> Result<f64, DataError> {
    let first = first.map(|line| line.strip_suffix('\r').unwrap_or(line));
    let Some(value) = first.and_then(|line| line.strip_prefix(HEADER_PREFIX)) else {
        return Err(DataError::parse(path, 1, format!("expected the header {HEADER_PREFIX:?} followed by dt")));
    };
    let dt = float(path, 1, "dt", value.trim())?;
    if dt <= 0.0 {
        return Err(DataError::parse(path, 1, "dt must be positive".to_owned()));
    }
    Ok(dt)
}

fn finish_case(
    path: &Path,
    case: i64,
    mut table: FrameTable,
    options: &SyntheticOptions,
    common_step: &mut Option<i64>,
    set: &mut WindowSet,
) -> Result<(), DataError> {
    let Some(frame_step) = table.derive_frame_step(path)? else {
        return Ok(());
    };
    match *common_step {
        Some(step) if step != frame_step => {
            return Err(DataError::format(
                path,
                format!("case {case} has frame step {frame_step}, earlier cases {step}; dt would be ambiguous"),
            ));
        }
        _ => *common_step = Some(frame_step),
    }
    let source = set.add_source(format!("case {case}"));
    let spec = WindowSpec {
        obs_len: options.obs_len,
        pred_len: options.pred_len,
        frame_step,
        stride: options.stride,
        min_agents: options.min_agents,
    };
    table.extract_windows(path, &spec, source, set)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::fmt::Write as _;
    use std::path::PathBuf;

    use super::*;

    const OPTIONS: SyntheticOptions = SyntheticOptions { obs_len: 8, pred_len: 12, stride: 1, min_agents: 2 };

    /// A row `case frame agent x y group`.
    type Row = (i64, i64, i64, f32, f32, i64);

    /// A fresh directory for one test.
    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("relnav-synthetic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    /// The tiny writer: the `relnav-crowd v1` format, as `crowd.dataset` writes it.
    fn write_part(dir: &Path, part: Part, dt: f64, rows: &[Row]) -> PathBuf {
        let mut text = format!("{HEADER_PREFIX}{dt}\n");
        for &(case, frame, agent, x, y, group) in rows {
            writeln!(text, "{case}\t{frame}\t{agent}\t{x}\t{y}\t{group}").expect("string write");
        }
        let path = dir.join(format!("{}.tsv", part.name()));
        std::fs::write(&path, text).expect("write fixture");
        path
    }

    fn position(case: i64, frame: i64, agent: i64) -> (f32, f32) {
        (case as f32 * 100.0 + frame as f32 * 0.1 + agent as f32, -0.37 * frame as f32 + 0.013 * agent as f32)
    }

    /// Case 0: agents 0..3 over frames 0..21, agent 2 switching group at frame 10.
    /// Case 1: agents 5, 6 over frames 0..20.
    fn fixture() -> Vec<Row> {
        let mut rows = Vec::new();
        for (case, agents, n_frames) in [(0, vec![0, 1, 2], 21), (1, vec![5, 6], 20)] {
            for frame in 0..n_frames {
                for &agent in &agents {
                    let (x, y) = position(case, frame, agent);
                    let group = if agent == 2 && 10 <= frame { 9 } else { agent / 2 };
                    rows.push((case, frame, agent, x, y, group));
                }
            }
        }
        rows
    }

    #[test]
    fn it_round_trips_the_written_format() {
        let dir = temp_dir("round-trip");
        write_part(&dir, Part::Train, 0.25, &fixture());
        let set = load(&dir, Part::Train, &OPTIONS).expect("loads");
        assert_eq!(set.protocol().dt, 0.25);
        assert_eq!(set.len(), 3);
        let sources: Vec<&str> = set.iter().map(|w| w.source).collect();
        assert_eq!(sources, vec!["case 0", "case 0", "case 1"]);
        for w in set.iter() {
            let case = if w.source == "case 0" { 0 } else { 1 };
            for (a, &agent) in w.agent_ids.iter().enumerate() {
                for t in 0..20 {
                    let frame = w.start_frame + t as i64;
                    let at = (a * 20 + t) * 2;
                    assert_eq!((w.positions[at], w.positions[at + 1]), position(case, frame, agent));
                    let group = w.groups.expect("synthetic has groups")[a * 20 + t];
                    assert_eq!(group, if agent == 2 && 10 <= frame { 9 } else { agent / 2 });
                }
            }
        }
        assert_eq!(set.window(1).start_frame, 1);
        assert_eq!(set.window(2).agent_ids, &[5, 6]);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn it_never_cuts_a_window_across_cases() {
        let dir = temp_dir("cross");
        // The same agents continue in case 1 where case 0 stops: 10 + 10 frames.
        let rows: Vec<Row> = (0..20)
            .flat_map(|frame| [0, 1].map(|agent| (frame / 10, frame, agent, frame as f32, agent as f32, 0)))
            .collect();
        write_part(&dir, Part::Val, 0.4, &rows);
        assert_eq!(load(&dir, Part::Val, &OPTIONS).expect("loads").len(), 0);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn it_names_the_line_of_an_unsorted_row_and_a_bad_header() {
        let dir = temp_dir("errors");
        let mut rows = fixture();
        rows.swap(4, 5);
        let path = write_part(&dir, Part::Test, 0.4, &rows);
        let err = load(&dir, Part::Test, &OPTIONS).expect_err("unsorted");
        let expected = format!("{}:7: rows must be sorted by case, frame, agent without repeats", path.display());
        assert!(err.to_string().starts_with(&expected), "{err}");
        std::fs::write(&path, "# relnav-crowd v2 dt=0.4 SECRET\n").expect("write");
        let err = load(&dir, Part::Test, &OPTIONS).expect_err("bad header");
        assert!(err.to_string().starts_with(&format!("{}:1: expected the header", path.display())), "{err}");
        assert!(!err.to_string().contains("SECRET"), "the file's text is quoted: {err}");
        std::fs::write(&path, format!("{HEADER_PREFIX}0.4\n0\t0\t0\t1.0\t2.0\n")).expect("write");
        let err = load(&dir, Part::Test, &OPTIONS).expect_err("short row");
        assert_eq!(err.to_string(), format!("{}:2: expected 6 fields, found 5", path.display()));
        let err = load(&dir, Part::Val, &OPTIONS).expect_err("missing part");
        assert!(matches!(err, DataError::Missing { .. }), "{err}");
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
