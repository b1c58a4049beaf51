//! Dataset loaders for the prediction benchmarks, the window store and the batcher.
//! It implements the data protocols of the paper's Section VI-B (ETH-UCY, SDD, NBA, synthetic).
//!
//! A [`DatasetConfig`](crate::predict::data::DatasetConfig) (the `dataset` section
//! of a job config) names a dataset and its protocol;
//! [`DatasetConfig::load`](crate::predict::data::DatasetConfig::load) reads one
//! [`Part`](crate::predict::data::Part) of it from the data root into a
//! [`WindowSet`](crate::predict::data::WindowSet): fixed-length windows of the agents
//! present in all their frames, in flat buffers. A
//! [`Batch`](crate::predict::data::Batch) pads windows of different agent counts to
//! `[batch_size, max_agents, n_frames, 2]` with a `[batch_size, max_agents]` mask,
//! centred on the last observed centroid and optionally rotated.
//!
//! ```no_run
//! use std::path::Path;
//! use relnav_worker::predict::data::{Batch, DatasetConfig, DatasetName, Part};
//! let config = DatasetConfig { name: DatasetName::EthUcy, ..DatasetConfig::default() };
//! let train = config.load(Path::new("/data"), Part::Train)?;
//! let batch = Batch::assemble(&train, &[0, 1, 2]);
//! assert_eq!(batch.positions.len(), 3 * batch.max_agents * 20 * 2);
//! # Ok::<(), relnav_worker::predict::data::DataError>(())
//! ```

/// Padded, masked, normalised batches in flat buffers.
mod batch;
/// The loaders' error type.
mod error;
/// ETH-UCY, leave one scene out.
pub mod eth_ucy;
/// NBA SportVU (SocialVAE release) at GroupNet's protocol.
pub mod nba;
/// Numbered lines and typed fields with file:line errors.
mod parse;
/// Stanford Drone Dataset in pixels.
pub mod sdd;
/// The crowd simulator's group datasets.
pub mod synthetic;
/// The window store and the sliding-window cutter.
mod window;

use std::path::{Path, PathBuf};

pub use batch::{Batch, batch_count, epoch_order};
pub use error::DataError;
pub use window::{AgentCount, AgentType, DifficultRule, Extras, NewWindow, Protocol, Unit, WindowRef, WindowSet};

use crate::job::ConfigError;

/// Which benchmark a config names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DatasetName {
    /// ETH-UCY, metres, directory `eth_ucy/` under the data root.
    EthUcy,
    /// Stanford Drone Dataset, pixels, directory `sdd/`.
    Sdd,
    /// NBA SportVU, GroupNet's "metres", directory `nba/`.
    Nba,
    /// The crowd simulator's output, metres, directory named by `split`.
    #[default]
    Synthetic,
}

impl DatasetName {
    /// How many windows of `part` a run that names no evaluation budget scores
    /// (validation each epoch, test at the end); `None`: every one. The real benchmarks
    /// are scored whole, as their protocol says. The synthetic crowds' 2,000 validation
    /// and 2,000 test cases (the paper's) give 12,000 windows each, which the full model
    /// scores with K = 20 at about 1.4 windows/s on one thread (`BENCHMARKS.md`
    /// "Evaluation budget"), so by default a synthetic run selects on the first 32
    /// validation windows and tests on the first 96, about 1.5 min in all
    /// (`train.max_val_batches: 0` and `eval.max_batches: 0` score every window).
    pub fn eval_windows(self, part: Part) -> Option<usize> {
        match (self, part) {
            (DatasetName::Synthetic, Part::Val) => Some(32),
            (DatasetName::Synthetic, Part::Test) => Some(96),
            _ => None,
        }
    }

    /// `budget` in batches of `batch_size` windows (0: all), or when it is `None` the
    /// dataset's budget for `part` ([`Self::eval_windows`]).
    pub fn eval_batches(self, part: Part, budget: Option<usize>, batch_size: usize) -> usize {
        budget.unwrap_or_else(|| self.eval_windows(part).map_or(0, |windows| batch_count(windows, batch_size, 0)))
    }
}

/// One of the three parts of a split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// Training windows.
    Train,
    /// Validation windows (held out of train where a dataset has no val split).
    Val,
    /// Test windows.
    Test,
}

impl Part {
    /// `train`, `val` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Val => "val",
            Self::Test => "test",
        }
    }
}

/// The `dataset` section of a prediction job's config. Every field has a default;
/// the protocol fields left out take the named dataset's standard values (see
/// [`DatasetConfig::with_defaults`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// Which dataset: `eth_ucy`, `sdd`, `nba` or `synthetic` (default).
    #[serde(default)]
    pub name: DatasetName,
    /// eth_ucy: the left-out scene, `eth` (default), `hotel`, `univ`, `zara1`,
    /// `zara2`. sdd: the pixel source, `trajnet` (default) or `pecnet`. nba: the
    /// set, `score` (default) or `rebound`. synthetic: the dataset directory,
    /// relative to the data root or absolute (default `synthetic`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<String>,
    /// Observed frames per window (eth_ucy, sdd, synthetic: 8; nba: 5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_len: Option<usize>,
    /// Predicted frames per window (eth_ucy, sdd, synthetic: 12; nba: 10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pred_len: Option<usize>,
    /// Window stride: in distinct frames of a source for eth_ucy and synthetic
    /// (default 1), in raw 0.12 s frames for nba (default 3, one 0.36 s step);
    /// sdd's fixed tracks ignore it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stride: Option<usize>,
    /// Fewest agents present in all frames that a window needs (eth_ucy and
    /// synthetic: 2; sdd and nba: 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_agents: Option<usize>,
    /// Which test windows form the difficult subset (default: more than 8 agents
    /// visible at the last observed frame).
    #[serde(default)]
    pub difficult: DifficultRule,
    /// For sdd and nba, which have no val split: val is every `holdout_every`-th
    /// train window (sdd) or clip (nba), starting with the first, and train the
    /// rest; 0 keeps all of train and makes val an error (default 10).
    #[serde(default = "DatasetConfig::default_holdout_every")]
    pub holdout_every: usize,
    /// nba: keep every `nba_subsample`-th raw frame (default 3, 0.36 s).
    #[serde(default = "DatasetConfig::default_nba_subsample")]
    pub nba_subsample: usize,
    /// nba: factor from feet to the unit used (default 28/94, GroupNet's "metres").
    #[serde(default = "DatasetConfig::default_nba_scale")]
    pub nba_scale: f64,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            name: DatasetName::default(),
            split: None,
            obs_len: None,
            pred_len: None,
            stride: None,
            min_agents: None,
            difficult: DifficultRule::default(),
            holdout_every: Self::default_holdout_every(),
            nba_subsample: Self::default_nba_subsample(),
            nba_scale: Self::default_nba_scale(),
        }
    }
}

impl DatasetConfig {
    fn default_holdout_every() -> usize {
        10
    }

    fn default_nba_subsample() -> usize {
        3
    }

    fn default_nba_scale() -> f64 {
        nba::FEET_TO_GROUPNET_METRES
    }

    /// This config with every optional field set to the named dataset's standard
    /// value where it was left out.
    #[must_use]
    pub fn with_defaults(&self) -> Self {
        let (split, obs_len, pred_len, stride, min_agents) = match self.name {
            DatasetName::EthUcy => ("eth", 8, 12, 1, 2),
            DatasetName::Sdd => ("trajnet", 8, 12, 1, 1),
            DatasetName::Nba => ("score", 5, 10, 3, 1),
            DatasetName::Synthetic => ("synthetic", 8, 12, 1, 2),
        };
        Self {
            split: Some(self.split.clone().unwrap_or_else(|| split.to_owned())),
            obs_len: Some(self.obs_len.unwrap_or(obs_len)),
            pred_len: Some(self.pred_len.unwrap_or(pred_len)),
            stride: Some(self.stride.unwrap_or(stride)),
            min_agents: Some(self.min_agents.unwrap_or(min_agents)),
            ..self.clone()
        }
    }

    /// Checks what serde cannot; field paths are relative to the section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.resolve().map(|_| ()).map_err(|err| match err {
            DataError::Config { field, message } => ConfigError::field(field, message),
            other => ConfigError::whole(other.to_string()),
        })
    }

    /// The directory this config reads under `data_root`.
    pub fn dataset_dir(&self, data_root: &Path) -> PathBuf {
        match self.name {
            DatasetName::EthUcy => data_root.join("eth_ucy"),
            DatasetName::Sdd => data_root.join("sdd"),
            DatasetName::Nba => data_root.join("nba"),
            DatasetName::Synthetic => data_root.join(self.with_defaults().split.unwrap_or_default()),
        }
    }

    /// Loads `part` from under `data_root`. A missing dataset is
    /// [`DataError::Missing`] naming the directory that was looked for.
    pub fn load(&self, data_root: &Path, part: Part) -> Result<WindowSet, DataError> {
        let resolved = self.resolve()?;
        let dir = self.dataset_dir(data_root);
        if !dir.is_dir() {
            let what = match self.name {
                DatasetName::EthUcy => "ETH-UCY dataset directory",
                DatasetName::Sdd => "SDD dataset directory",
                DatasetName::Nba => "NBA dataset directory",
                DatasetName::Synthetic => "synthetic dataset directory",
            };
            return Err(DataError::Missing { path: dir, what: what.into() });
        }
        match self.name {
            DatasetName::EthUcy => eth_ucy::load(
                &dir,
                &resolved.split,
                part,
                &eth_ucy::EthUcyOptions {
                    obs_len: resolved.obs_len,
                    pred_len: resolved.pred_len,
                    stride: resolved.stride,
                    min_agents: resolved.min_agents,
                },
            ),
            DatasetName::Sdd => sdd::load(
                &dir,
                part,
                &sdd::SddOptions {
                    source: sdd::SddSource::from_name(&resolved.split).expect("resolve checked the SDD source"),
                    obs_len: resolved.obs_len,
                    pred_len: resolved.pred_len,
                    min_agents: resolved.min_agents,
                    holdout_every: self.holdout_every,
                },
            ),
            DatasetName::Nba => nba::load(
                &dir,
                part,
                &nba::NbaOptions {
                    set: &resolved.split,
                    obs_len: resolved.obs_len,
                    pred_len: resolved.pred_len,
                    subsample: self.nba_subsample,
                    stride: resolved.stride,
                    min_agents: resolved.min_agents,
                    scale: self.nba_scale,
                    holdout_every: self.holdout_every,
                },
            ),
            DatasetName::Synthetic => synthetic::load(
                &dir,
                part,
                &synthetic::SyntheticOptions {
                    obs_len: resolved.obs_len,
                    pred_len: resolved.pred_len,
                    stride: resolved.stride,
                    min_agents: resolved.min_agents,
                },
            ),
        }
    }

    fn resolve(&self) -> Result<Resolved, DataError> {
        let full = self.with_defaults();
        let resolved = Resolved {
            split: full.split.expect("with_defaults sets split"),
            obs_len: full.obs_len.expect("with_defaults sets obs_len"),
            pred_len: full.pred_len.expect("with_defaults sets pred_len"),
            stride: full.stride.expect("with_defaults sets stride"),
            min_agents: full.min_agents.expect("with_defaults sets min_agents"),
        };
        let bad = |field: &'static str, message: String| Err(DataError::Config { field, message });
        if resolved.obs_len < 1 {
            return bad("obs_len", "must be at least 1".into());
        }
        if resolved.pred_len < 1 {
            return bad("pred_len", "must be at least 1".into());
        }
        if resolved.stride < 1 {
            return bad("stride", "must be at least 1".into());
        }
        match self.name {
            DatasetName::EthUcy if !eth_ucy::SCENES.contains(&resolved.split.as_str()) => {
                return bad("split", format!("ETH-UCY scene must be one of {}", eth_ucy::SCENES.join(", ")));
            }
            DatasetName::Sdd if sdd::SddSource::from_name(&resolved.split).is_none() => {
                return bad("split", "SDD source must be trajnet or pecnet".into());
            }
            DatasetName::Sdd if 20 < resolved.obs_len + resolved.pred_len => {
                return bad("pred_len", "SDD tracks have 20 samples; obs_len + pred_len must not exceed 20".into());
            }
            DatasetName::Nba if !matches!(resolved.split.as_str(), "score" | "rebound") => {
                return bad("split", "NBA set must be score or rebound".into());
            }
            DatasetName::Synthetic if resolved.split.is_empty() => {
                return bad("split", "synthetic dataset directory must not be empty".into());
            }
            _ => {}
        }
        if !(1..=1000).contains(&self.nba_subsample) {
            return bad("nba_subsample", "must be in 1..=1000".into());
        }
        if !(0.0 < self.nba_scale && self.nba_scale <= 1000.0) {
            return bad("nba_scale", "must be positive, at most 1000".into());
        }
        if 1000 < self.holdout_every {
            return bad("holdout_every", "must be at most 1000 (0: no val split)".into());
        }
        if 10_000 < self.difficult.more_than {
            return bad("difficult.more_than", "must be at most 10000 agents".into());
        }
        for (field, value) in
            [("obs_len", resolved.obs_len), ("pred_len", resolved.pred_len), ("stride", resolved.stride)]
        {
            if 1000 < value {
                return bad(field, "must be at most 1000".into());
            }
        }
        if 10_000 < resolved.min_agents {
            return bad("min_agents", "must be at most 10000".into());
        }
        Ok(resolved)
    }
}

/// The effective protocol values of a config.
struct Resolved {
    split: String,
    obs_len: usize,
    pred_len: usize,
    stride: usize,
    min_agents: usize,
}

/// Where tests find the real benchmark data.
#[cfg(test)]
pub(crate) mod test_data {
    use std::path::PathBuf;

    /// The shared data root (`RELNAV_DATA`, else `../../shared/data` from the
    /// crate), or `None` with a printed reason when `dir` is absent under it.
    ///
    /// # Panics
    /// When the data is absent and `CI=true`: CI must run the real-data tests.
    pub(crate) fn root_with(dir: &str) -> Option<PathBuf> {
        let root = std::env::var_os("RELNAV_DATA")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
        if root.join(dir).is_dir() {
            return Some(root);
        }
        let reason = format!("{} is absent; set RELNAV_DATA to the benchmark data", root.join(dir).display());
        if std::env::var("CI").is_ok_and(|ci| ci == "true") {
            panic!("CI=true and {reason}");
        }
        eprintln!("skipping: {reason}");
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(json: serde_json::Value) -> Result<DatasetConfig, String> {
        serde_json::from_value(json).map_err(|err| err.to_string())
    }

    #[test]
    fn a_budget_given_wins_zero_is_every_window_and_only_synthetic_data_has_a_default() {
        let synthetic = DatasetName::Synthetic;
        assert_eq!(synthetic.eval_batches(Part::Test, Some(3), 16), 3);
        assert_eq!(synthetic.eval_batches(Part::Test, Some(0), 16), 0, "0 is every window");
        let windows = synthetic.eval_windows(Part::Test).expect("a default");
        assert_eq!(synthetic.eval_batches(Part::Test, None, 16), windows.div_ceil(16));
        assert!(
            synthetic.eval_batches(Part::Val, None, 7) * 7 >= synthetic.eval_windows(Part::Val).expect("a default")
        );
        for real in [DatasetName::EthUcy, DatasetName::Sdd, DatasetName::Nba] {
            assert_eq!(real.eval_batches(Part::Test, None, 16), 0, "{real:?} is scored whole, as its protocol says");
            assert_eq!(real.eval_batches(Part::Val, None, 16), 0);
        }
    }

    #[test]
    fn it_defaults_every_field() {
        let config = parse(serde_json::json!({})).expect("empty section is valid");
        assert_eq!(config, DatasetConfig::default());
        assert_eq!(config.name, DatasetName::Synthetic);
        assert_eq!(config.holdout_every, 10);
        assert!((config.nba_scale - 28.0 / 94.0).abs() < 1e-15);
        let synthetic = parse(serde_json::json!({ "name": "synthetic" })).expect("valid");
        assert_eq!(synthetic.with_defaults().obs_len, Some(8));
        assert_eq!(synthetic.with_defaults().split.as_deref(), Some("synthetic"));
        assert!(synthetic.validate().is_ok());
    }

    #[test]
    fn it_fills_each_datasets_protocol() {
        let check = |name: &str, expect: (&str, usize, usize, usize, usize)| {
            let full = parse(serde_json::json!({ "name": name })).expect("valid").with_defaults();
            let got = (
                full.split.as_deref().expect("set"),
                full.obs_len.expect("set"),
                full.pred_len.expect("set"),
                full.stride.expect("set"),
                full.min_agents.expect("set"),
            );
            assert_eq!(got, expect, "{name}");
        };
        check("eth_ucy", ("eth", 8, 12, 1, 2));
        check("sdd", ("trajnet", 8, 12, 1, 1));
        check("nba", ("score", 5, 10, 3, 1));
        check("synthetic", ("synthetic", 8, 12, 1, 2));
        let overridden = parse(serde_json::json!({ "name": "nba", "obs_len": 8, "split": "rebound" }))
            .expect("valid")
            .with_defaults();
        assert_eq!(
            (overridden.obs_len, overridden.pred_len, overridden.split.as_deref()),
            (Some(8), Some(10), Some("rebound"))
        );
    }

    #[test]
    fn it_rejects_unknown_fields_and_names() {
        let err = parse(serde_json::json!({ "name": "eth_ucy", "scene": "eth" })).expect_err("unknown field");
        assert!(err.contains("unknown field `scene`"), "{err}");
        let err = parse(serde_json::json!({ "name": "ethucy" })).expect_err("unknown name");
        assert!(err.contains("unknown variant `ethucy`"), "{err}");
        let err =
            parse(serde_json::json!({ "difficult": { "more_than": 8, "rule": "x" } })).expect_err("nested unknown");
        assert!(err.contains("unknown field `rule`"), "{err}");
    }

    #[test]
    fn it_validates_what_serde_cannot() {
        let check = |json: serde_json::Value, field: &str| {
            let err = parse(json).expect("parses").validate().expect_err("invalid");
            assert_eq!(err.field.as_deref(), Some(field), "{err}");
        };
        check(serde_json::json!({ "name": "eth_ucy", "split": "eht" }), "split");
        check(serde_json::json!({ "name": "sdd", "split": "ynet" }), "split");
        check(serde_json::json!({ "name": "sdd", "pred_len": 13 }), "pred_len");
        check(serde_json::json!({ "name": "nba", "split": "dunk" }), "split");
        check(serde_json::json!({ "obs_len": 0 }), "obs_len");
        check(serde_json::json!({ "stride": 0 }), "stride");
        check(serde_json::json!({ "name": "nba", "nba_scale": -1.0 }), "nba_scale");
        assert!(parse(serde_json::json!({ "name": "eth_ucy", "split": "zara2" })).expect("parses").validate().is_ok());
    }

    #[test]
    fn it_names_the_missing_dataset_directory() {
        let root = Path::new("/nonexistent/relnav-data");
        for name in [DatasetName::EthUcy, DatasetName::Sdd, DatasetName::Nba, DatasetName::Synthetic] {
            let config = DatasetConfig { name, ..DatasetConfig::default() };
            let err = config.load(root, Part::Train).expect_err("missing");
            assert!(matches!(err, DataError::Missing { .. }), "{err}");
            let expected = config.dataset_dir(root);
            assert!(err.to_string().starts_with(&format!("dataset not found: {}", expected.display())), "{err}");
        }
    }

    #[test]
    fn it_loads_a_synthetic_directory_relative_to_the_root_or_absolute() {
        let root = std::env::temp_dir().join(format!("relnav-config-synthetic-{}", std::process::id()));
        let dir = root.join("crowds-a");
        std::fs::create_dir_all(&dir).expect("temp dir");
        let mut text = format!("{}0.25\n", synthetic::HEADER_PREFIX);
        for frame in 0..20 {
            for agent in 0..3 {
                text.push_str(&format!("4\t{frame}\t{agent}\t{}\t{}\t{}\n", frame as f32 * 0.5, agent, agent % 2));
            }
        }
        std::fs::write(dir.join("test.tsv"), text).expect("write");
        let relative = DatasetConfig { split: Some("crowds-a".into()), ..DatasetConfig::default() };
        let absolute = DatasetConfig { split: Some(dir.display().to_string()), ..DatasetConfig::default() };
        for config in [relative, absolute] {
            let set = config.load(&root, Part::Test).expect("loads");
            assert_eq!((set.len(), set.window(0).n_agents(), set.window(0).source), (1, 3, "case 4"));
            assert!(set.has_groups() && !set.has_agent_types());
        }
        let err = DatasetConfig::default().load(&root, Part::Test).expect_err("no synthetic/ under the root");
        assert_eq!(
            err.to_string(),
            format!("dataset not found: {} (synthetic dataset directory)", root.join("synthetic").display())
        );
        std::fs::remove_dir_all(&root).expect("clean up");
    }

    #[test]
    fn it_round_trips_through_serde() {
        let config = DatasetConfig { name: DatasetName::Nba, stride: Some(1), ..DatasetConfig::default() };
        let json = serde_json::to_value(&config).expect("serializes");
        assert_eq!(json["name"], "nba");
        assert!(json.get("obs_len").is_none(), "unset protocol fields stay unset: {json}");
        assert_eq!(parse(json).expect("parses"), config);
    }
}
