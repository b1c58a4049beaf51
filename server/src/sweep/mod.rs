//! Sweep specs as users submit them (YAML or JSON), and their expansion into the
//! runs to queue: the product of the grid, times the seeds, each config validated.
//!
//! Expansion is pure: it touches no database, so a bad sweep is refused before
//! anything is stored.

/// Bodies read within bounds on depth, values and sizes; duplicate keys refused.
pub mod document;
/// libyaml's event stream, walked safely.
mod yaml_events;

use std::collections::BTreeMap;

use relnav_worker::job::{ConfigError, Prepared, Registry, Requires};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Largest seed accepted: seeds must survive JSON's doubles exactly.
pub const MAX_SEED: u64 = 1 << 53;
/// The most CPUs a sweep may require: no worker has more threads than this.
pub const MAX_CPUS: u32 = 1024;
/// The longest sweep name, characters.
pub const MAX_NAME_CHARS: usize = 200;

/// A submitted sweep, before expansion.
#[derive(Debug, Clone, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// A name for listings.
    #[schema(min_length = 1, pattern = r"\S")]
    pub name: String,
    /// The job kind every run of the sweep has.
    #[schema(min_length = 1)]
    pub kind: String,
    /// The job config shared by all runs; grid values are set into it.
    #[serde(default = "empty_object")]
    #[schema(value_type = Object)]
    pub base: Value,
    /// Dotted config paths mapped to the values to try; the product is expanded.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub grid: BTreeMap<String, Vec<Value>>,
    /// Seeds: every grid point runs once per seed.
    #[serde(default = "default_seeds")]
    #[schema(min_items = 1)]
    pub seeds: Vec<u64>,
    /// Higher runs first.
    #[serde(default)]
    pub priority: i64,
    /// Attempts before a failing run is dead.
    #[serde(default = "default_max_attempts")]
    pub max_attempts: u32,
    /// Resources every run needs; defaults to what the kind asks for.
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub requires: Option<Requires>,
    /// Runs or whole sweeps that must succeed before these runs start.
    #[serde(default)]
    pub depends_on: Vec<Dependency>,
    /// Queue new runs even where an identical (kind, config, seed) run exists.
    #[serde(default)]
    pub rerun: bool,
    /// How the sweep's result table is best shown (used by `relnav quickstart`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<TableHint>,
}

/// The rows and metrics a sweep's table shows by default.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct TableHint {
    /// Config paths labelling the rows (default: the grid's paths).
    #[serde(default)]
    pub rows: Vec<String>,
    /// A config path whose values become columns.
    #[serde(default)]
    pub cols: Option<String>,
    /// Metrics, in order (default: every metric of the results).
    #[serde(default)]
    pub metrics: Vec<String>,
}

/// Something a sweep waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Dependency {
    /// Every run of that sweep.
    Sweep(i64),
    /// That one run.
    Run(i64),
}

fn empty_object() -> Value {
    Value::Object(Map::new())
}

fn default_seeds() -> Vec<u64> {
    vec![0]
}

fn default_max_attempts() -> u32 {
    3
}

/// A run the sweep asks for, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRun {
    /// The grid values (and the seed) that produced it, for display.
    pub point: Value,
    /// The canonical config.
    pub prepared: Prepared,
    /// The run's seed.
    pub seed: u64,
}

/// Why a sweep was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct SpecError {
    /// The dotted field at fault (`grid.model.preset`, `base.episodes`, `seeds`).
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
    /// Whether the body could not be read at all (HTTP 400 rather than 422).
    pub malformed: bool,
}

impl SpecError {
    /// A 422-class error naming `field`.
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: Some(field.into()), message: message.into(), malformed: false }
    }
}

/// The body's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// JSON.
    Json,
    /// YAML (which also reads most JSON).
    Yaml,
}

impl SweepSpec {
    /// Reads the one spec of a request body (see [`SweepSpec::parse_all`]); a body
    /// holding several sweeps is `malformed` here.
    pub fn parse(body: &[u8], format: Format) -> Result<Self, SpecError> {
        let mut specs = Self::parse_all(body, format)?;
        match specs.len() {
            1 => Ok(specs.remove(0)),
            n => Err(SpecError {
                field: None,
                message: format!("expected one sweep, the body holds {n}"),
                malformed: true,
            }),
        }
    }

    /// Reads every spec of a request body (a YAML body may hold several documents):
    /// first as documents within [`document`]'s bounds (a syntax error or a broken
    /// bound is `malformed`), then as specs (a schema error names its field; with
    /// several documents the message names the document).
    pub fn parse_all(body: &[u8], format: Format) -> Result<Vec<Self>, SpecError> {
        let documents = document::read_documents(body, format)?;
        if documents.is_empty() {
            return Err(SpecError { field: None, message: "the body holds no sweep".into(), malformed: true });
        }
        let several = 1 < documents.len();
        documents
            .iter()
            .enumerate()
            .map(|(index, document)| {
                Self::from_document(document).map_err(|err| match several {
                    true => SpecError { message: format!("document {}: {}", index + 1, err.message), ..err },
                    false => err,
                })
            })
            .collect()
    }

    /// A spec from one document; a schema error names its field.
    fn from_document(document: &Value) -> Result<Self, SpecError> {
        serde_path_to_error::deserialize(document).map_err(|err| {
            let path = err.path().to_string();
            let message = err.into_inner().to_string();
            let field = match path.as_str() {
                // The path names an unknown or missing field itself, except at the root.
                "." | "" => ["unknown field `", "missing field `"]
                    .iter()
                    .find_map(|prefix| message.split(prefix).nth(1))
                    .and_then(|rest| rest.split('`').next())
                    .map(str::to_owned),
                _ => Some(path),
            };
            SpecError { field, message, malformed: false }
        })
    }

    /// How many runs the grid and seeds ask for (saturating).
    pub fn run_count(&self) -> usize {
        self.grid.values().fold(self.seeds.len(), |acc, values| acc.saturating_mul(values.len()))
    }

    /// Checks the spec and expands it into validated runs, refusing grids that
    /// would make more than `cap` runs.
    pub fn expand(&self, registry: &Registry, cap: usize) -> Result<Vec<PlannedRun>, SpecError> {
        let kind = registry.get(&self.kind).ok_or_else(|| {
            SpecError::invalid(
                "kind",
                format!("unknown job kind `{}`; known: {}", self.kind, registry.names().join(", ")),
            )
        })?;
        if self.name.trim().is_empty() {
            return Err(SpecError::invalid("name", "must not be empty"));
        }
        if MAX_NAME_CHARS < self.name.chars().count() {
            return Err(SpecError::invalid("name", format!("must be at most {MAX_NAME_CHARS} characters")));
        }
        if self.name.chars().any(char::is_control) {
            return Err(SpecError::invalid("name", "must not hold control characters (NUL, newlines, tabs)"));
        }
        if !self.base.is_object() {
            return Err(SpecError::invalid("base", "must be a mapping of config fields"));
        }
        if self.seeds.is_empty() {
            return Err(SpecError::invalid("seeds", "must list at least one seed"));
        }
        if let Some(seed) = self.seeds.iter().find(|&&seed| MAX_SEED < seed) {
            return Err(SpecError::invalid("seeds", format!("seed {seed} is above 2^53")));
        }
        if !(1..=100).contains(&self.max_attempts) {
            return Err(SpecError::invalid("max_attempts", "must be between 1 and 100"));
        }
        if let Some(requires) = self.requires
            && !(1..=MAX_CPUS).contains(&requires.cpus)
        {
            return Err(SpecError::invalid(
                "requires.cpus",
                format!("{} is outside 1..={MAX_CPUS}: no worker could claim the runs", requires.cpus),
            ));
        }
        for (path, values) in &self.grid {
            if path.is_empty() || path.split('.').any(str::is_empty) {
                return Err(SpecError::invalid(format!("grid.{path}"), "is not a dotted config path"));
            }
            if values.is_empty() {
                return Err(SpecError::invalid(format!("grid.{path}"), "lists no values"));
            }
        }
        let count = self.run_count();
        if cap < count {
            return Err(SpecError::invalid("grid", format!("expands to {count} runs, over the cap of {cap}")));
        }

        let paths: Vec<&String> = self.grid.keys().collect();
        let mut runs = Vec::with_capacity(count);
        for choice in Odometer::new(self.grid.values().map(Vec::len).collect()) {
            let mut config = self.base.clone();
            let mut point = Map::new();
            for (path, &index) in paths.iter().zip(&choice) {
                let value = self.grid[*path][index].clone();
                set_path(&mut config, path, value.clone())
                    .map_err(|message| SpecError::invalid(format!("grid.{path}"), message))?;
                point.insert((*path).clone(), value);
            }
            let prepared = kind.prepare(&config).map_err(|err| locate(err, &paths, &point))?;
            let prepared = match self.requires {
                Some(requires) => Prepared { requires, ..prepared },
                None => prepared,
            };
            for &seed in &self.seeds {
                let mut point = point.clone();
                point.insert("seed".into(), Value::from(seed));
                runs.push(PlannedRun { point: Value::Object(point), prepared: prepared.clone(), seed });
            }
        }
        Ok(runs)
    }
}

/// Places a config error under `grid.` when a grid path produced the field,
/// otherwise under `base.`.
fn locate(err: ConfigError, paths: &[&String], point: &Map<String, Value>) -> SpecError {
    let field = err.field.clone().unwrap_or_default();
    let from_grid = paths.iter().any(|path| {
        field == **path || field.starts_with(&format!("{path}.")) || path.starts_with(&format!("{field}."))
    });
    let (prefix, note) = match (from_grid, point.is_empty()) {
        (true, _) => ("grid", format!(" (grid point {})", Value::Object(point.clone()))),
        (false, _) => ("base", String::new()),
    };
    let field = match field.is_empty() {
        true => prefix.to_owned(),
        false => format!("{prefix}.{field}"),
    };
    SpecError { field: Some(field), message: format!("{}{note}", err.message), malformed: false }
}

/// Sets `value` at a dotted `path` inside `config`, creating mappings on the way.
fn set_path(config: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let mut parts = path.split('.').peekable();
    let mut node = config;
    while let Some(part) = parts.next() {
        let Value::Object(map) = node else {
            return Err(format!("cannot set `{part}`: its parent is not a mapping in `base`"));
        };
        if parts.peek().is_none() {
            map.insert(part.to_owned(), value);
            return Ok(());
        }
        node = map.entry(part.to_owned()).or_insert_with(empty_object);
    }
    Ok(())
}

/// Reads the value at a dotted `path`, if every step exists.
pub fn get_path<'a>(value: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(value, |node, part| node.get(part))
}

/// The value at a dotted `path` to change, if every step is an object's field.
pub fn get_path_mut<'a>(value: &'a mut Value, path: &str) -> Option<&'a mut Value> {
    path.split('.').try_fold(value, |node, part| node.as_object_mut()?.get_mut(part))
}

/// Counts through every combination of indices, last digit fastest.
struct Odometer {
    sizes: Vec<usize>,
    next: Option<Vec<usize>>,
}

impl Odometer {
    fn new(sizes: Vec<usize>) -> Self {
        let next = match sizes.contains(&0) {
            true => None,
            false => Some(vec![0; sizes.len()]),
        };
        Self { sizes, next }
    }
}

impl Iterator for Odometer {
    type Item = Vec<usize>;

    fn next(&mut self) -> Option<Vec<usize>> {
        let current = self.next.take()?;
        let mut following = current.clone();
        for digit in (0..following.len()).rev() {
            following[digit] += 1;
            if following[digit] < self.sizes[digit] {
                self.next = Some(following);
                return Some(current);
            }
            following[digit] = 0;
        }
        Some(current)
    }
}

#[cfg(test)]
mod tests {
    use relnav_worker::nav::ppo::PpoConfig;
    use relnav_worker::sim::env::EnvConfig;
    use serde_json::json;

    use super::*;

    fn spec(yaml: &str) -> Result<Vec<PlannedRun>, SpecError> {
        SweepSpec::parse(yaml.as_bytes(), Format::Yaml)?.expand(&Registry::with_test_kinds(), 100)
    }

    fn check_err(yaml: &str, field: Option<&str>, needle: &str) {
        let err = spec(yaml).unwrap_err();
        assert_eq!(err.field.as_deref(), field, "{err:?}");
        assert!(err.message.contains(needle), "{err:?}");
    }

    /// Every sweep of every `experiments/*.yaml` file, expanded with the standard kinds:
    /// (file, sweep name, kind, runs).
    fn experiment_sweeps() -> Vec<(String, String, String, Vec<PlannedRun>)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
        let mut sweeps = Vec::new();
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).expect("experiments/ exists") {
            let path = entry.expect("listable").path();
            if path.extension().and_then(|e| e.to_str()) != Some("yaml") {
                continue;
            }
            files += 1;
            let text = std::fs::read_to_string(&path).expect("readable");
            let documents = crate::client::sweep_documents(&text).expect("YAML documents");
            assert!(!documents.is_empty(), "{}: no sweep", path.display());
            for document in documents {
                let body = serde_json::to_vec(&document).expect("serializes");
                let spec = SweepSpec::parse(&body, Format::Json);
                let expanded = spec.clone().and_then(|s| s.expand(&Registry::standard(), 100_000));
                match (spec, expanded) {
                    (Ok(spec), Ok(runs)) => sweeps.push((path.display().to_string(), spec.name, spec.kind, runs)),
                    (_, Err(err)) | (Err(err), _) => panic!("{}: sweep {}: {err:?}", path.display(), document["name"]),
                }
            }
        }
        assert!(files >= 4, "only {files} sweep files found");
        sweeps
    }

    #[test]
    fn every_sweep_in_experiments_expands_with_the_standard_kinds() {
        assert!(!experiment_sweeps().is_empty());
    }

    /// The environments (reward included) that the navigation sweeps of `experiments/`
    /// run their episodes in, each once, with the gamma their returns are discounted at.
    fn experiment_envs() -> Vec<(String, EnvConfig, relnav_worker::sim::forecast::ForecastSource, f64)> {
        use relnav_worker::nav::config::NavTrainConfig;
        use relnav_worker::sim::eval::NavEvalConfig;
        let mut envs: Vec<(String, EnvConfig, _, f64)> = Vec::new();
        for (file, name, kind, runs) in experiment_sweeps() {
            for run in runs {
                let canonical = run.prepared.canonical.clone();
                let (env, forecast, gamma) = match kind.as_str() {
                    "nav.train" => {
                        let config: NavTrainConfig = serde_json::from_value(canonical).expect("canonical");
                        (config.effective_env(), config.forecast.clone(), config.ppo.gamma)
                    }
                    "nav.eval" => {
                        let config: NavEvalConfig = serde_json::from_value(canonical).expect("canonical");
                        (config.effective_env(), config.forecast.clone(), PpoConfig::default().gamma)
                    }
                    _ => continue,
                };
                if !envs.iter().any(|(_, e, f, g)| *e == env && *f == forecast && *g == gamma) {
                    envs.push((format!("{file}: {name}"), env, forecast, gamma));
                }
            }
        }
        envs
    }

    /// Section V: "the robot receives a high reward when reaching the goal". For every
    /// reward a navigation sweep of `experiments/` uses, scripted robots that never arrive
    /// (standing, parking 1 m short, circling the start, drifting away from the groups) earn
    /// less mean return on validation cases than one that drives to its goal with ORCA,
    /// undiscounted and at PPO's gamma. A learned forecaster is stood in for by constant
    /// velocity (the reward's form, not the forecasts, decides the ranking).
    #[test]
    fn every_reward_in_experiments_ranks_arrival_first() {
        use relnav_worker::sim::forecast::ConstantVelocity;
        use relnav_worker::sim::scripted::audit;
        let envs = experiment_envs();
        assert!(envs.len() >= 3, "only {} navigation environments found", envs.len());
        for (source, env, forecast, gamma) in envs {
            let forecaster = forecast.builtin().unwrap_or_else(|| std::sync::Arc::new(ConstantVelocity));
            let returns = audit(&env, forecaster, 32, gamma).expect("the audit runs");
            let arrive = returns[0];
            for other in &returns[1..] {
                assert!(
                    other.mean_return < arrive.mean_return
                        && other.mean_discounted_return < arrive.mean_discounted_return,
                    "{source}: {other:?} earns as much as {arrive:?}\nreward: {}",
                    serde_json::to_string(&env.reward).expect("serialises"),
                );
            }
        }
    }

    #[test]
    fn grid_times_seeds_expands_in_order() {
        let runs = spec("name: a\nkind: test.sleep\ngrid: { value: [1, 2], steps: [1, 2, 3] }\nseeds: [5, 6]").unwrap();
        assert_eq!(runs.len(), 12);
        assert_eq!(runs[0].point, json!({ "steps": 1, "value": 1, "seed": 5 }));
        assert_eq!(runs[1].point, json!({ "steps": 1, "value": 1, "seed": 6 }));
        assert_eq!(runs[2].point, json!({ "steps": 1, "value": 2, "seed": 5 }));
        assert_eq!(runs[11].prepared.canonical["steps"], json!(3));
    }

    #[test]
    fn no_grid_is_one_point() {
        assert_eq!(spec("name: a\nkind: test.sleep").unwrap().len(), 1);
    }

    #[test]
    fn bad_specs_name_the_field() {
        check_err("name: a\nkind: nope", Some("kind"), "unknown job kind `nope`");
        check_err("name: a\nkind: test.sleep\ncolour: red", Some("colour"), "unknown field");
        check_err("name: a\nkind: test.sleep\nbase: { valu: 1 }", Some("base.valu"), "unknown field");
        check_err("name: a\nkind: test.sleep\ngrid: { sleep_ms: [x] }", Some("grid.sleep_ms"), "invalid type");
        check_err("name: a\nkind: test.sleep\ngrid: { value: [] }", Some("grid.value"), "lists no values");
        check_err(
            "name: a\nkind: test.sleep\ngrid: { value: [1,2,3,4,5,6,7,8,9,10,11] }\nseeds: [1,2,3,4,5,6,7,8,9,10]",
            Some("grid"),
            "over the cap",
        );
        check_err("name: a\nkind: test.sleep\nseeds: []", Some("seeds"), "at least one seed");
        check_err("name: a\nkind: test.sleep\nseeds: nope", Some("seeds"), "invalid type");
        check_err("kind: test.sleep", Some("name"), "missing field");
        check_err("name: a\nkind: test.sleep\nbase: { steps: 0 }", Some("base.steps"), "at least 1");
    }

    #[test]
    fn malformed_yaml_is_malformed() {
        let err = SweepSpec::parse(b"name: \"unterminated\nkind: x", Format::Yaml).unwrap_err();
        assert!(err.malformed, "{err:?}");
        assert!(err.message.starts_with("malformed YAML"), "{err:?}");
        let err = SweepSpec::parse(b"{\"name\": ", Format::Json).unwrap_err();
        assert!(err.malformed, "{err:?}");
    }

    #[test]
    fn nested_grid_paths_create_mappings() {
        let mut config = json!({});
        set_path(&mut config, "model.preset", json!("full")).unwrap();
        assert_eq!(config, json!({ "model": { "preset": "full" } }));
        assert_eq!(get_path(&config, "model.preset"), Some(&json!("full")));
        let mut scalar = json!({ "model": 3 });
        assert!(set_path(&mut scalar, "model.preset", json!("x")).is_err());
    }
}

#[cfg(test)]
mod ranges {
    use relnav_worker::job::Registry;
    use serde_json::{Value, json};

    /// Fields that are absent from a default config but may be set.
    const OPTIONAL: &[(&str, &[&str])] = &[(
        "predict.train",
        &[
            "model.edge_types",
            "model.hyperedge_types",
            "model.max_hyperedges",
            "model.prediction_period",
            "model.encoding_horizon",
            "model.hidden",
            "model.gru_hidden",
            "model.tau",
            "model.output_variance",
            "model.kl_weight",
            "model.smoothness_weight",
            "model.sharpness_weight",
            "model.sparsity_weight",
            "model.membership_information_weight",
            "dataset.obs_len",
            "dataset.pred_len",
            "dataset.stride",
            "dataset.min_agents",
            "train.lr_step_epochs",
            "train.warmup_epochs",
            "train.patience",
            "eval.output_sigma",
        ],
    )];

    fn numeric_leaves(value: &Value, path: &str, out: &mut Vec<String>) {
        match value {
            Value::Object(map) => {
                for (key, value) in map {
                    let path = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
                    numeric_leaves(value, &path, out);
                }
            }
            Value::Number(_) => out.push(path.to_owned()),
            _ => {}
        }
    }

    #[test]
    fn every_numeric_config_field_refuses_values_no_run_could_use() {
        let registry = Registry::standard();
        let mut checked = 0;
        for kind in registry.kinds() {
            let base = match kind.name() {
                "predict.train" => json!({ "dataset": { "name": "synthetic" } }),
                "predict.eval" => json!({ "checkpoint": "c.bpk", "dataset": { "name": "synthetic" } }),
                _ => json!({}),
            };
            let prepared = kind.prepare(&base).unwrap_or_else(|err| panic!("{}: {err:?}", kind.name()));
            let mut paths = Vec::new();
            numeric_leaves(&prepared.canonical, "", &mut paths);
            let optional = OPTIONAL.iter().filter(|(name, _)| *name == kind.name()).flat_map(|(_, paths)| *paths);
            paths.extend(optional.map(|path| (*path).to_owned()));
            for path in paths {
                let with = |value: &Value| {
                    let mut config = prepared.canonical.clone();
                    super::set_path(&mut config, &path, value.clone()).expect("a mapping path");
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| kind.prepare(&config)))
                        .unwrap_or_else(|_| panic!("{}: {path} = {value} panics", kind.name()))
                };
                // Counts past 2^63, a trillion seconds or metres or times a weight.
                for absurd in [json!(9_223_372_036_854_775_808u64), json!(1e12), json!(-1e12), json!(1e300)] {
                    let err =
                        with(&absurd).err().unwrap_or_else(|| panic!("{}: {path} = {absurd} accepted", kind.name()));
                    assert!(err.field.is_some(), "{}: {path} = {absurd}: no field named: {err:?}", kind.name());
                }
                for edge in [json!(-1), json!(0), json!(-1.5), json!(1e6)] {
                    let _ = with(&edge);
                }
                checked += 1;
            }
        }
        assert!(100 < checked, "only {checked} fields checked");
    }

    #[test]
    fn horizons_and_counts_past_their_bounds_are_refused() {
        let registry = Registry::standard();
        let nav = registry.get("nav.eval").expect("nav.eval");
        for (config, field) in [
            (json!({ "episodes": 9_223_372_036_854_775_808u64 }), "episodes"),
            (json!({ "orca": { "time_horizon": -1 } }), "orca.time_horizon"),
            (json!({ "orca": { "time_horizon": 0 } }), "orca.time_horizon"),
            (
                json!({ "env": { "world": { "orca": { "time_horizon_obst": -1 } } } }),
                "env.world.orca.time_horizon_obst",
            ),
            (
                json!({ "env": { "scenario": { "group_size_max": 9_223_372_036_854_775_808u64 } } }),
                "env.scenario.group_size_max",
            ),
            (json!({ "dsoa": { "reactivity": 0 } }), "dsoa.reactivity"),
        ] {
            let err = nav.prepare(&config).expect_err("refused");
            assert_eq!(err.field.as_deref(), Some(field), "{config}: {err:?}");
        }
    }
}
