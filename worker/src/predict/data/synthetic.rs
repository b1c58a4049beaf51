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
        return Err(DataError::Missing {
            path: dir.to_owned(),
            what: "synthetic dataset directory".into(),
        });
    }
    let path = dir.join(format!("{}.tsv", part.name()));
    let text = read_text(&path)?;
    let header_dt = parse_header(&path, text.lines().next())?;

    let protocol = Protocol {
        obs_len: options.obs_len,
        pred_len: options.pred_len,
        dt: header_dt,
        unit: Unit::Metres,
    };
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
        return Err(DataError::parse(
            path,
            1,
            format!(
                "expected the header {HEADER_PREFIX:?} followed by dt, found {:?}",
                first.unwrap_or("")
            ),
        ));
    };
    let dt = float(path, 1, "dt", value.trim())?;
    if dt <= 0.0 {
        return Err(DataError::parse(
            path,
            1,
            format!("dt must be positive, found {dt}"),
        ));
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
                format!(
                    "case {case} has frame step {frame_step}, earlier cases {step}; dt would be ambiguous"
                ),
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
