//! Result tables: runs grouped by config paths, each cell the mean ± standard
//! deviation of a metric over seeds (Welford), with how many runs failed, were
//! cancelled or are still to come.
//!
//! This is how the paper's Tables I-VI are generated from the database; rendering
//! to Markdown, CSV, LaTeX (booktabs) and JSON lives here too.

use std::collections::HashMap;
use std::fmt::Write as _;

use serde::Serialize;
use serde_json::Value;

use crate::run::RunStatus;
use crate::sweep::get_path;

/// Running mean and variance (Welford's algorithm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Welford {
    n: u64,
    mean: f64,
    m2: f64,
}

impl Welford {
    /// Adds one value.
    pub fn push(&mut self, value: f64) {
        self.n += 1;
        let delta = value - self.mean;
        self.mean += delta / self.n as f64;
        self.m2 += delta * (value - self.mean);
    }

    /// Values added.
    pub fn count(&self) -> u64 {
        self.n
    }

    /// The mean, if any value was added.
    pub fn mean(&self) -> Option<f64> {
        (0 < self.n).then_some(self.mean)
    }

    /// The sample standard deviation (n - 1), if at least two values were added.
    pub fn std(&self) -> Option<f64> {
        (1 < self.n).then(|| (self.m2 / (self.n - 1) as f64).sqrt())
    }
}

/// The row or column "path" that labels each run by its seed, which is stored beside the
/// config rather than in it (no kind's config has a top-level `seed`: tested).
pub const SEED_PATH: &str = "seed";

/// What a table groups by and shows.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSpec {
    /// Config paths (or [`SEED_PATH`]) whose values label the rows.
    pub rows: Vec<String>,
    /// A config path (or [`SEED_PATH`]) whose values become column groups, if any.
    pub cols: Option<String>,
    /// Metric names (keys of the result's `metrics`, or dotted result paths).
    pub metrics: Vec<String>,
}

/// One run as the table sees it: the labels and metric values it contributes.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// The JSON text at each row path, then at the column path (`None`: absent).
    pub labels: Vec<Option<String>>,
    /// Its status.
    pub status: RunStatus,
    /// Each metric's value, for succeeded runs that report it.
    pub values: Vec<Option<f64>>,
}

impl RunRow {
    /// Extracts what `spec` needs from a run's config, seed and result.
    pub fn extract(spec: &TableSpec, config: &Value, seed: u64, status: RunStatus, result: Option<&Value>) -> Self {
        let label = |path: &String| match path == SEED_PATH {
            true => Some(seed.to_string()),
            false => get_path(config, path).map(|value| value.to_string()),
        };
        let labels = spec.label_paths().map(label).collect();
        let values = spec.metrics.iter().map(|metric| result.and_then(|result| metric_value(result, metric))).collect();
        Self { labels, status, values }
    }
}

/// The longest config path or metric name a table accepts, bytes.
pub const MAX_PATH_BYTES: usize = 128;
/// The most row paths, column path and metrics one table may name together: each is an
/// argument of one SQL function call, and SQLite allows about a thousand.
pub const MAX_TABLE_PATHS: usize = 200;

impl TableSpec {
    /// The row paths, then the column path.
    pub fn label_paths(&self) -> impl Iterator<Item = &String> {
        self.rows.iter().chain(&self.cols)
    }

    /// Checks every row and column path and metric name is a dotted path of plain
    /// keys (`A-Z a-z 0-9 _ -` between dots, at most [`MAX_PATH_BYTES`]), naming the
    /// query parameter of the first that is not.
    pub fn check(&self) -> Result<(), TableError> {
        let count = self.rows.len() + usize::from(self.cols.is_some()) + self.metrics.len();
        if MAX_TABLE_PATHS < count {
            return Err(TableError {
                field: if self.rows.len() <= self.metrics.len() { "metric" } else { "rows" },
                message: format!("{count} paths and metrics; a table names at most {MAX_TABLE_PATHS} together"),
            });
        }
        let named = self.rows.iter().map(|path| ("rows", path));
        let named = named.chain(self.cols.iter().map(|path| ("cols", path)));
        for (field, path) in named.chain(self.metrics.iter().map(|path| ("metric", path))) {
            let plain = |key: &str| {
                !key.is_empty() && key.bytes().all(|byte| byte.is_ascii_alphanumeric() || byte == b'_' || byte == b'-')
            };
            if MAX_PATH_BYTES < path.len() || !path.split('.').all(plain) {
                let shown = crate::quote::prefix(path, crate::quote::QUOTED_BYTES).escape_debug().to_string();
                return Err(TableError {
                    field,
                    message: format!(
                        "`{shown}` is not a dotted path of plain keys (A-Z a-z 0-9 _ - between dots, \
                         at most {MAX_PATH_BYTES} bytes)"
                    ),
                });
            }
        }
        Ok(())
    }
}

/// One cell: a metric's statistics for one row and column.
#[derive(Debug, Clone, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Cell {
    /// Row labels, one per row path.
    pub row: Vec<String>,
    /// Column label, when the table has a column path.
    pub col: Option<String>,
    /// The metric's name.
    pub metric: String,
    /// Mean over succeeded runs that report the metric.
    pub mean: Option<f64>,
    /// Sample standard deviation over them (n - 1), when n >= 2.
    pub std: Option<f64>,
    /// How many values the mean is over.
    pub n: u64,
    /// Runs of this cell that failed or died.
    pub failed: u64,
    /// Runs of this cell cancelled before they finished (not failures: stopped by a user).
    #[serde(default)]
    pub cancelled: u64,
    /// Runs of this cell still queued or leased.
    pub pending: u64,
}

/// How many runs of a cell did not give values, by why.
#[derive(Debug, Clone, Copy, Default)]
struct Unfinished {
    failed: u64,
    cancelled: u64,
    pending: u64,
}

/// A computed table.
#[derive(Debug, Clone, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Table {
    /// The row paths.
    pub rows: Vec<String>,
    /// The column path.
    pub cols: Option<String>,
    /// The metrics.
    pub metrics: Vec<String>,
    /// Distinct row labels, in order of first appearance.
    pub row_labels: Vec<Vec<String>>,
    /// Distinct column labels, in order of first appearance.
    pub col_labels: Vec<Option<String>>,
    /// Cells, row-major, then column, then metric.
    pub cells: Vec<Cell>,
}

impl Table {
    /// The tables of several sweeps as one, a leading `sweep` row label naming each
    /// part (Table VI: a sweep per row). The parts must share columns and metrics.
    pub fn stack(parts: Vec<(String, Table)>) -> Result<Table, TableError> {
        let mut parts = parts.into_iter();
        let Some((first_label, first)) = parts.next() else {
            return Err(TableError { field: "sweep", message: "name at least one sweep".into() });
        };
        let mut stacked =
            Table { rows: vec!["sweep".to_owned()], row_labels: Vec::new(), cells: Vec::new(), ..first.clone() };
        stacked.rows.extend(first.rows.iter().cloned());
        for (label, part) in std::iter::once((first_label, first)).chain(parts) {
            if (&part.cols, &part.metrics, &part.rows) != (&stacked.cols, &stacked.metrics, &stacked.rows[1..].to_vec())
            {
                return Err(TableError {
                    field: "sweep",
                    message: format!("sweep `{label}`: other rows, columns or metrics"),
                });
            }
            for col in &part.col_labels {
                if !stacked.col_labels.contains(col) {
                    stacked.col_labels.push(col.clone());
                }
            }
            let prefixed =
                |row: &[String]| std::iter::once(label.clone()).chain(row.iter().cloned()).collect::<Vec<_>>();
            stacked.row_labels.extend(part.row_labels.iter().map(|row| prefixed(row)));
            stacked.cells.extend(part.cells.into_iter().map(|cell| Cell { row: prefixed(&cell.row), ..cell }));
        }
        Ok(stacked)
    }
}

/// Why a table cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct TableError {
    /// The query parameter at fault.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

/// Groups `runs` and computes every cell.
pub fn compute(spec: &TableSpec, runs: &[RunRow]) -> Result<Table, TableError> {
    if spec.metrics.is_empty() {
        return Err(TableError { field: "metric", message: "name at least one metric".into() });
    }
    for (index, path) in spec.label_paths().enumerate() {
        let field = if index < spec.rows.len() { "rows" } else { "cols" };
        if !runs.is_empty() && runs.iter().all(|run| run.labels[index].is_none()) {
            return Err(TableError { field, message: format!("`{path}` is not a config path of any run") });
        }
    }

    let mut row_labels: Vec<Vec<String>> = Vec::new();
    let mut col_labels: Vec<Option<String>> = Vec::new();
    let mut row_index: HashMap<Vec<String>, usize> = HashMap::new();
    let mut col_index: HashMap<Option<String>, usize> = HashMap::new();
    // (row, col) -> per-metric statistics and the runs without values
    let mut groups: HashMap<(usize, usize), (Vec<Welford>, Unfinished)> = HashMap::new();
    for run in runs {
        let row: Vec<String> = run.labels[..spec.rows.len()].iter().map(|text| label(text.as_deref())).collect();
        let col = spec.cols.as_ref().map(|_| label(run.labels[spec.rows.len()].as_deref()));
        let r = *row_index.entry(row.clone()).or_insert_with(|| {
            row_labels.push(row);
            row_labels.len() - 1
        });
        let c = *col_index.entry(col.clone()).or_insert_with(|| {
            col_labels.push(col);
            col_labels.len() - 1
        });
        let group = groups
            .entry((r, c))
            .or_insert_with(|| (vec![Welford::default(); spec.metrics.len()], Unfinished::default()));
        match run.status {
            RunStatus::Succeeded => {
                for (stats, value) in group.0.iter_mut().zip(&run.values) {
                    if let Some(value) = value {
                        stats.push(*value);
                    }
                }
            }
            RunStatus::Failed | RunStatus::Dead => group.1.failed += 1,
            RunStatus::Cancelled => group.1.cancelled += 1,
            RunStatus::Queued | RunStatus::Leased => group.1.pending += 1,
        }
    }

    let mut cells = Vec::with_capacity(row_labels.len() * col_labels.len() * spec.metrics.len());
    for (r, row) in row_labels.iter().enumerate() {
        for (c, col) in col_labels.iter().enumerate() {
            let Some((stats, unfinished)) = groups.get(&(r, c)) else { continue };
            for (stat, metric) in stats.iter().zip(&spec.metrics) {
                cells.push(Cell {
                    row: row.clone(),
                    col: col.clone(),
                    metric: metric.clone(),
                    mean: stat.mean(),
                    std: stat.std(),
                    n: stat.count(),
                    failed: unfinished.failed,
                    cancelled: unfinished.cancelled,
                    pending: unfinished.pending,
                });
            }
        }
    }
    Ok(Table {
        rows: spec.rows.clone(),
        cols: spec.cols.clone(),
        metrics: spec.metrics.clone(),
        row_labels,
        col_labels,
        cells,
    })
}

fn metric_value(result: &Value, metric: &str) -> Option<f64> {
    result.get("metrics").and_then(|metrics| metrics.get(metric)).or_else(|| get_path(result, metric))?.as_f64()
}

/// A label from a value's JSON text: strings without their quotes, others as written.
fn label(text: Option<&str>) -> String {
    match text.map(serde_json::from_str::<Value>) {
        None | Some(Ok(Value::Null)) => "-".to_owned(),
        Some(Ok(Value::String(text))) => text,
        Some(Ok(_)) | Some(Err(_)) => text.unwrap_or_default().to_owned(),
    }
}

/// Output formats of a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum TableFormat {
    /// A Markdown pipe table.
    Md,
    /// Long-form CSV: one line per cell.
    Csv,
    /// A LaTeX booktabs tabular.
    Tex,
    /// The [`Table`] as JSON.
    Json,
}

impl Table {
    /// Renders the table; `digits` is the number of decimals shown.
    pub fn render(&self, format: TableFormat, digits: usize) -> String {
        match format {
            TableFormat::Md => self.render_grid(digits, &GridStyle::MARKDOWN),
            TableFormat::Tex => self.render_grid(digits, &GridStyle::LATEX),
            TableFormat::Csv => self.render_csv(),
            TableFormat::Json => serde_json::to_string_pretty(self).expect("tables serialize"),
        }
    }

    fn headers(&self) -> Vec<String> {
        let mut headers: Vec<String> = match self.rows.is_empty() {
            true => vec!["runs".to_owned()],
            false => self.rows.clone(),
        };
        for col in &self.col_labels {
            for metric in &self.metrics {
                headers.push(match (&self.cols, col) {
                    (Some(path), Some(col)) => format!("{metric} ({path}={col})"),
                    _ => metric.clone(),
                });
            }
        }
        headers
    }

    fn render_grid(&self, digits: usize, style: &GridStyle) -> String {
        let per_row = self.col_labels.len() * self.metrics.len();
        let mut out = String::new();
        out.push_str(style.begin(1 + per_row.max(1) + self.rows.len().saturating_sub(1)).as_str());
        let headers: Vec<String> = self.headers().iter().map(|h| (style.escape)(h)).collect();
        out.push_str(&style.line(&headers));
        out.push_str(style.rule(headers.len()).as_str());
        let index: HashMap<(&[String], Option<&str>, &str), &Cell> = self
            .cells
            .iter()
            .map(|cell| ((cell.row.as_slice(), cell.col.as_deref(), cell.metric.as_str()), cell))
            .collect();
        for row in &self.row_labels {
            let mut line: Vec<String> = match row.is_empty() {
                true => vec!["all".to_owned()],
                false => row.iter().map(|label| (style.escape)(label)).collect(),
            };
            for col in &self.col_labels {
                for metric in &self.metrics {
                    let cell = index.get(&(row.as_slice(), col.as_deref(), metric.as_str()));
                    line.push(cell.map(|cell| (style.cell)(cell, digits)).unwrap_or_else(|| "-".to_owned()));
                }
            }
            out.push_str(&style.line(&line));
        }
        out.push_str(style.end);
        out
    }

    fn render_csv(&self) -> String {
        let mut out = String::new();
        let mut header: Vec<String> = self.rows.clone();
        header.extend(["col".to_owned(), "metric".into(), "mean".into(), "std".into(), "n".into()]);
        header.extend(["failed".to_owned(), "cancelled".into(), "pending".into()]);
        out.push_str(&header.iter().map(|h| csv_field(h)).collect::<Vec<_>>().join(","));
        out.push('\n');
        for cell in &self.cells {
            let mut fields: Vec<String> = cell.row.iter().map(|label| csv_field(label)).collect();
            fields.push(csv_field(cell.col.as_deref().unwrap_or("")));
            fields.push(csv_field(&cell.metric));
            fields.push(cell.mean.map(|v| v.to_string()).unwrap_or_default());
            fields.push(cell.std.map(|v| v.to_string()).unwrap_or_default());
            fields.push(cell.n.to_string());
            fields.push(cell.failed.to_string());
            fields.push(cell.cancelled.to_string());
            fields.push(cell.pending.to_string());
            let _ = writeln!(out, "{}", fields.join(","));
        }
        out
    }
}

/// How a grid-shaped format spells its parts.
struct GridStyle {
    begin: fn(usize) -> String,
    line: fn(&[String]) -> String,
    rule: fn(usize) -> String,
    end: &'static str,
    escape: fn(&str) -> String,
    cell: fn(&Cell, usize) -> String,
}

impl GridStyle {
    const MARKDOWN: GridStyle = GridStyle {
        begin: |_| String::new(),
        line: |fields| format!("| {} |\n", fields.join(" | ")),
        rule: |n| format!("|{}\n", "---|".repeat(n)),
        end: "",
        escape: |text| text.replace('|', "\\|"),
        cell: |cell, digits| format!("{} ({})", value_text(cell, digits, " ± "), notes_text(cell)),
    };
    const LATEX: GridStyle = GridStyle {
        begin: |n| format!("\\begin{{tabular}}{{l{}}}\n\\toprule\n", "r".repeat(n.saturating_sub(1))),
        line: |fields| format!("{} \\\\\n", fields.join(" & ")),
        rule: |_| "\\midrule\n".to_owned(),
        end: "\\bottomrule\n\\end{tabular}\n",
        escape: |text| {
            text.chars().fold(String::new(), |mut out, ch| {
                match ch {
                    '_' | '%' | '&' | '#' | '$' | '{' | '}' => {
                        out.push('\\');
                        out.push(ch);
                    }
                    _ => out.push(ch),
                }
                out
            })
        },
        cell: |cell, digits| match cell.mean {
            Some(_) => format!("${}$ ({})", value_text(cell, digits, " \\pm "), notes_text(cell)),
            None => format!("- ({})", notes_text(cell)),
        },
    };

    fn begin(&self, n: usize) -> String {
        (self.begin)(n)
    }

    fn line(&self, fields: &[String]) -> String {
        (self.line)(fields)
    }

    fn rule(&self, n: usize) -> String {
        (self.rule)(n)
    }
}

fn value_text(cell: &Cell, digits: usize, pm: &str) -> String {
    match (cell.mean, cell.std) {
        (Some(mean), Some(std)) => format!("{mean:.digits$}{pm}{std:.digits$}"),
        (Some(mean), None) => format!("{mean:.digits$}"),
        (None, _) => "-".to_owned(),
    }
}

fn notes_text(cell: &Cell) -> String {
    let mut notes = vec![format!("n={}", cell.n)];
    if 0 < cell.failed {
        notes.push(format!("{} failed", cell.failed));
    }
    if 0 < cell.cancelled {
        notes.push(format!("{} cancelled", cell.cancelled));
    }
    if 0 < cell.pending {
        notes.push(format!("{} pending", cell.pending));
    }
    notes.join(", ")
}

fn csv_field(text: &str) -> String {
    match text.contains([',', '"', '\n']) {
        true => format!("\"{}\"", text.replace('"', "\"\"")),
        false => text.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn run(policy: &str, episodes: u64, status: RunStatus, sr: Option<f64>) -> (Value, RunStatus, Option<Value>) {
        (json!({ "policy": policy, "episodes": episodes }), status, sr.map(|sr| json!({ "metrics": { "sr": sr } })))
    }

    fn rows(spec: &TableSpec) -> Vec<RunRow> {
        sample()
            .iter()
            .map(|(config, status, result)| RunRow::extract(spec, config, 0, *status, result.as_ref()))
            .collect()
    }

    fn sample() -> Vec<(Value, RunStatus, Option<Value>)> {
        vec![
            run("orca", 10, RunStatus::Succeeded, Some(0.8)),
            run("orca", 10, RunStatus::Succeeded, Some(0.9)),
            run("orca", 10, RunStatus::Succeeded, Some(1.0)),
            run("dsoa", 10, RunStatus::Succeeded, Some(0.5)),
            run("dsoa", 10, RunStatus::Dead, None),
            run("dsoa", 10, RunStatus::Queued, None),
            run("dsoa", 10, RunStatus::Cancelled, None),
        ]
    }

    #[test]
    fn tables_of_several_sweeps_stack_under_their_names() {
        let spec = spec(&["policy"], None, &["sr"]);
        let table = compute(&spec, &rows(&spec)).expect("computes");
        let stacked = Table::stack(vec![("a".into(), table.clone()), ("b".into(), table.clone())]).expect("stacks");
        assert_eq!(stacked.rows, ["sweep", "policy"]);
        let labels: Vec<String> = stacked.row_labels.iter().map(|row| row.join("/")).collect();
        assert_eq!(labels, ["a/orca", "a/dsoa", "b/orca", "b/dsoa"]);
        assert_eq!(stacked.cells.len(), 2 * table.cells.len());
        let md = stacked.render(TableFormat::Md, 2);
        assert!(md.contains("| b | orca |"), "{md}");
        // Round trip through JSON, as `relnav table` reads the server's tables.
        let back: Table = serde_json::from_str(&table.render(TableFormat::Json, 3)).expect("parses");
        assert_eq!(back.cells.len(), table.cells.len());
        let other = compute(&spec_other(), &rows(&spec_other())).expect("computes");
        let err = Table::stack(vec![("a".into(), table), ("c".into(), other)]).expect_err("other metrics");
        assert!(err.message.contains("sweep `c`"), "{err}");
    }

    fn spec_other() -> TableSpec {
        spec(&["policy"], None, &["sr", "episodes"])
    }

    #[test]
    fn only_plain_dotted_paths_are_accepted() {
        let check = |rows: &[&str], cols: Option<&str>, metrics: &[&str]| spec(rows, cols, metrics).check();
        assert_eq!(check(&["model.preset", "policy"], Some("env.world-size_2"), &["sr_pct", "metrics.x"]), Ok(()));
        let refused =
            |rows: &[&str], cols: Option<&str>, metrics: &[&str]| check(rows, cols, metrics).unwrap_err().field;
        assert_eq!(refused(&["\0"], None, &["x"]), "rows");
        assert_eq!(refused(&["a\0b"], None, &["x"]), "rows");
        assert_eq!(refused(&["a..b"], None, &["x"]), "rows");
        assert_eq!(refused(&["a"], Some("$.a"), &["x"]), "cols");
        assert_eq!(refused(&["a"], Some("a\"b"), &["x"]), "cols");
        assert_eq!(refused(&["a"], None, &["x", "y[0]"]), "metric");
        assert_eq!(refused(&["a"], None, &[&"m".repeat(MAX_PATH_BYTES + 1)]), "metric");
        assert!(check(&["\0"], None, &["x"]).unwrap_err().message.contains("`\\0`"));
        let many: Vec<String> = (0..MAX_TABLE_PATHS).map(|i| format!("m{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(refused(&["a"], None, &many), "metric");
        assert_eq!(check(&[], None, &many), Ok(()));
    }

    fn spec(rows: &[&str], cols: Option<&str>, metrics: &[&str]) -> TableSpec {
        TableSpec {
            rows: rows.iter().map(|s| s.to_string()).collect(),
            cols: cols.map(str::to_owned),
            metrics: metrics.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn welford_matches_the_two_pass_formula() {
        let values = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let mut stats = Welford::default();
        values.iter().for_each(|&v| stats.push(v));
        let mean = values.iter().sum::<f64>() / 8.0;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 7.0;
        assert_eq!(stats.mean(), Some(5.0));
        assert!((stats.std().unwrap() - var.sqrt()).abs() < 1e-12);
        let mut one = Welford::default();
        one.push(3.0);
        assert_eq!((one.mean(), one.std()), (Some(3.0), None));
    }

    #[test]
    fn cells_average_over_seeds_and_count_failures_and_cancellations_apart() {
        let table = compute(&spec(&["policy"], None, &["sr"]), &rows(&spec(&["policy"], None, &["sr"]))).unwrap();
        assert_eq!(table.row_labels, vec![vec!["orca".to_owned()], vec!["dsoa".to_owned()]]);
        let orca = &table.cells[0];
        assert!((orca.mean.unwrap() - 0.9).abs() < 1e-12);
        assert!((orca.std.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!((orca.n, orca.failed, orca.cancelled, orca.pending), (3, 0, 0, 0));
        let dsoa = &table.cells[1];
        assert_eq!((dsoa.mean, dsoa.n, dsoa.failed, dsoa.cancelled, dsoa.pending), (Some(0.5), 1, 1, 1, 1));
    }

    #[test]
    fn markdown_and_latex_and_csv_render_every_cell() {
        let table = compute(&spec(&["policy"], None, &["sr"]), &rows(&spec(&["policy"], None, &["sr"]))).unwrap();
        let md = table.render(TableFormat::Md, 2);
        assert_eq!(
            md,
            "| policy | sr |\n|---|---|\n| orca | 0.90 ± 0.10 (n=3) |\n| dsoa | 0.50 (n=1, 1 failed, 1 cancelled, 1 pending) |\n"
        );
        let tex = table.render(TableFormat::Tex, 2);
        assert!(tex.starts_with("\\begin{tabular}{lr}\n\\toprule\npolicy & sr \\\\\n\\midrule\n"), "{tex}");
        assert!(tex.contains("orca & $0.90 \\pm 0.10$ (n=3) \\\\"), "{tex}");
        assert!(tex.ends_with("\\bottomrule\n\\end{tabular}\n"), "{tex}");
        let csv = table.render(TableFormat::Csv, 2);
        assert_eq!(csv.lines().next(), Some("policy,col,metric,mean,std,n,failed,cancelled,pending"));
        assert_eq!(csv.lines().count(), 3);
        let json: Value = serde_json::from_str(&table.render(TableFormat::Json, 2)).unwrap();
        assert_eq!(json["cells"][0]["n"], json!(3));
    }

    #[test]
    fn columns_split_metrics() {
        let table = compute(
            &spec(&["episodes"], Some("policy"), &["sr"]),
            &rows(&spec(&["episodes"], Some("policy"), &["sr"])),
        )
        .unwrap();
        let md = table.render(TableFormat::Md, 1);
        assert!(md.starts_with("| episodes | sr (policy=orca) | sr (policy=dsoa) |"), "{md}");
    }

    #[test]
    fn unknown_paths_and_no_metric_are_refused() {
        let err = compute(&spec(&["polcy"], None, &["sr"]), &rows(&spec(&["polcy"], None, &["sr"]))).unwrap_err();
        assert_eq!(err.field, "rows");
        let err = compute(&spec(&["policy"], None, &[]), &rows(&spec(&["policy"], None, &[]))).unwrap_err();
        assert_eq!(err.field, "metric");
    }
}
