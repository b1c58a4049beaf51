//! The `crowd.dataset` job kind: train/val/test human trajectories with ground-truth
//! group labels from the group crowd simulator (paper Section VI-A, 5k/2k/2k cases).
//!
//! Format `relnav-crowd v1`, one UTF-8 file per split (`train.tsv`, `val.tsv`, `test.tsv`):
//! a header line `# relnav-crowd v1 dt=<seconds between frames>`, then tab-separated rows
//! `case frame agent x y group` (integers; x, y in metres with 4 decimals), sorted by case,
//! frame, agent; beside them `meta.json` (config, seed, counts). Files live under
//! `cache_dir/crowd-<16 hex of sha256(canonical config, seed)>/` and are reused when present.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

use super::metrics::spread_summary;
use super::scenario::{ScenarioConfig, generate};
use super::world::WorldConfig;
use crate::job::{ConfigError, JobContext, JobError, JobKind, JobOutput, Phase};

/// The format's version tag, first line of every split file.
pub const FORMAT_VERSION: &str = "relnav-crowd v1";

/// Which random stream family a case comes from: each split draws its own cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaseSplit {
    /// RelationalPredictor training cases.
    Train,
    /// RelationalPredictor validation cases.
    Val,
    /// RelationalPredictor test cases.
    Test,
    /// Navigation training episodes (RL).
    NavTrain,
    /// Navigation test episodes (`nav.eval`'s reported cases, the paper's 500).
    NavTest,
    /// Navigation validation episodes: tuning baselines and settings, never reported
    /// as results (disjoint from `NavTest`).
    NavVal,
}

impl CaseSplit {
    /// The stream of [`JobContext::rng`] that case `case` of this split uses.
    pub fn stream(self, case: u64) -> u64 {
        let tag: u64 = match self {
            Self::Train => 1,
            Self::Val => 2,
            Self::Test => 3,
            Self::NavTrain => 4,
            Self::NavTest => 5,
            Self::NavVal => 6,
        };
        (tag << 40) | case
    }
}

/// The config of `crowd.dataset`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrowdDatasetConfig {
    /// Training cases (paper: 5000).
    #[serde(default = "CrowdDatasetConfig::default_train_cases")]
    pub train_cases: u64,
    /// Validation cases (paper: 2000).
    #[serde(default = "CrowdDatasetConfig::default_eval_cases")]
    pub val_cases: u64,
    /// Test cases (paper: 2000).
    #[serde(default = "CrowdDatasetConfig::default_eval_cases")]
    pub test_cases: u64,
    /// Simulation steps per case after the start frame (the paper gives none; 48 x 0.25 s = 12 s).
    #[serde(default = "CrowdDatasetConfig::default_steps_per_case")]
    pub steps_per_case: u64,
    /// Every `record_stride`-th step is written as a frame (2: 0.5 s between frames).
    #[serde(default = "CrowdDatasetConfig::default_record_stride")]
    pub record_stride: u64,
    /// The distribution of cases.
    #[serde(default)]
    pub scenario: ScenarioConfig,
    /// The world's dynamics.
    #[serde(default)]
    pub world: WorldConfig,
}

impl CrowdDatasetConfig {
    fn default_train_cases() -> u64 {
        5000
    }
    fn default_eval_cases() -> u64 {
        2000
    }
    fn default_steps_per_case() -> u64 {
        48
    }
    fn default_record_stride() -> u64 {
        2
    }
}

impl Default for CrowdDatasetConfig {
    fn default() -> Self {
        serde_json::from_value(json!({})).expect("every dataset field has a default")
    }
}

/// `crowd.dataset`: writes the synthetic trajectory dataset into the cache.
pub struct CrowdDatasetKind;

impl JobKind for CrowdDatasetKind {
    const NAME: &'static str = "crowd.dataset";
    const DESCRIPTION: &'static str = "group crowd simulator trajectories with group labels (train/val/test TSV)";
    type Config = CrowdDatasetConfig;

    fn validate(config: &CrowdDatasetConfig) -> Result<(), ConfigError> {
        config.scenario.validate().map_err(|err| err.within("scenario"))?;
        ConfigError::check_range("train_cases", config.train_cases, 1..=1_000_000)?;
        ConfigError::check_range("val_cases", config.val_cases, 1..=1_000_000)?;
        ConfigError::check_range("test_cases", config.test_cases, 1..=1_000_000)?;
        ConfigError::check_range("steps_per_case", config.steps_per_case, 1..=100_000)?;
        ConfigError::check_range("record_stride", config.record_stride, 1..=config.steps_per_case)?;
        config.world.validate().map_err(|err| err.within("world"))
    }

    fn run(config: CrowdDatasetConfig, ctx: &JobContext) -> Result<JobOutput, JobError> {
        let started = Instant::now();
        let (dir, cached) = write_dataset(&config, ctx)?;
        let meta: Value = serde_json::from_slice(&std::fs::read(dir.join("meta.json"))?)
            .map_err(|err| JobError::Failed(format!("meta.json does not parse: {err}")))?;
        let mut output = JobOutput::default();
        for split in ["train", "val", "test"] {
            for count in ["cases", "rows", "humans"] {
                let value = meta["counts"][split][count].as_f64().unwrap_or(0.0);
                output.metrics.insert(format!("{split}_{count}"), value);
            }
            for (stat, name) in [("mean", "group_spread_mean_m"), ("p95", "group_spread_p95_m")] {
                if let Some(value) = meta["counts"][split]["group_spread_m"][stat].as_f64() {
                    output.metrics.insert(format!("{split}_{name}"), value);
                }
            }
        }
        output.metrics.insert("cached".into(), f64::from(u8::from(cached)));
        output.metrics.insert("seconds".into(), started.elapsed().as_secs_f64());
        output.details = json!({
            "dir": dir.display().to_string(),
            "format": FORMAT_VERSION,
            "cached": cached,
            "counts": meta["counts"],
        });
        Ok(output)
    }
}

/// The cache directory name for a config and seed: `crowd-<16 hex>`.
pub fn dataset_dir_name(config: &CrowdDatasetConfig, seed: u64) -> String {
    let canonical = sorted_json(&serde_json::to_value(config).expect("configs serialize"));
    let mut hasher = Sha256::new();
    hasher.update(canonical.as_bytes());
    hasher.update(format!("\nseed={seed}").as_bytes());
    let digest = hex::encode(hasher.finalize());
    format!("crowd-{}", &digest[..16])
}

/// Writes (or finds) the dataset for `config` and the context's seed; returns its
/// directory and whether it was already there.
pub fn write_dataset(config: &CrowdDatasetConfig, ctx: &JobContext) -> Result<(PathBuf, bool), JobError> {
    let final_dir = ctx.cache_dir().join(dataset_dir_name(config, ctx.seed()));
    if final_dir.join("meta.json").is_file() {
        return Ok((final_dir, true));
    }
    ctx.begin_phase(Phase::Generate);
    std::fs::create_dir_all(ctx.cache_dir())?;
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let tmp_dir =
        ctx.cache_dir().join(format!(".tmp-{}-{}-{nanos}", dataset_dir_name(config, ctx.seed()), std::process::id()));
    std::fs::create_dir_all(&tmp_dir)?;
    let result = write_splits(config, ctx, &tmp_dir);
    if let Err(err) = result {
        let _ = std::fs::remove_dir_all(&tmp_dir);
        return Err(err);
    }
    match std::fs::rename(&tmp_dir, &final_dir) {
        Ok(()) => Ok((final_dir, false)),
        // Another run finished the same dataset first: its files are identical.
        Err(_) if final_dir.join("meta.json").is_file() => {
            let _ = std::fs::remove_dir_all(&tmp_dir);
            Ok((final_dir, true))
        }
        Err(err) => {
            let _ = std::fs::remove_dir_all(&tmp_dir);
            Err(err.into())
        }
    }
}

/// Cases simulated per parallel batch (bounds memory; cancel is polled between batches).
const BATCH: u64 = 128;

fn write_splits(config: &CrowdDatasetConfig, ctx: &JobContext, dir: &Path) -> Result<(), JobError> {
    let splits = [
        ("train", CaseSplit::Train, config.train_cases),
        ("val", CaseSplit::Val, config.val_cases),
        ("test", CaseSplit::Test, config.test_cases),
    ];
    let total_cases: u64 = splits.iter().map(|s| s.2).sum();
    let frame_dt = config.world.dt * config.record_stride as f64;
    let mut done = 0u64;
    let mut counts = serde_json::Map::new();
    for (name, split, n_cases) in splits {
        let file = std::fs::File::create(dir.join(format!("{name}.tsv")))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "# {FORMAT_VERSION} dt={frame_dt}")?;
        let (mut rows, mut humans, mut spreads) = (0u64, 0u64, Vec::new());
        let mut start = 0;
        while start < n_cases {
            ctx.check_cancelled()?;
            let end = (start + BATCH).min(n_cases);
            let cases: Vec<Result<SimulatedCase, JobError>> = ctx
                .pool()
                .install(|| (start..end).into_par_iter().map(|case| simulate_case(config, ctx, split, case)).collect());
            for case in cases {
                let case = case?;
                out.write_all(case.text.as_bytes())?;
                rows += case.rows;
                humans += case.humans;
                spreads.extend(case.group_spreads);
            }
            done += end - start;
            ctx.set_progress(done, total_cases);
            start = end;
        }
        out.flush()?;
        let spread = spread_summary(spreads.into_iter()).map(|(mean, p95)| json!({ "mean": mean, "p95": p95 }));
        counts
            .insert(name.into(), json!({ "cases": n_cases, "rows": rows, "humans": humans, "group_spread_m": spread }));
    }
    let meta = json!({
        "format": FORMAT_VERSION,
        "frame_dt": frame_dt,
        "columns": ["case", "frame", "agent", "x", "y", "group"],
        "config": serde_json::to_value(config).expect("configs serialize"),
        "seed": ctx.seed(),
        "counts": Value::Object(counts),
    });
    let text = serde_json::to_string_pretty(&meta).expect("meta serializes");
    std::fs::write(dir.join("meta.json"), text + "\n")?;
    Ok(())
}

/// One simulated case.
struct SimulatedCase {
    /// Its TSV rows.
    text: String,
    /// Rows written.
    rows: u64,
    /// Humans in the case.
    humans: u64,
    /// Group spreads at the recorded frames (groups of two or more).
    group_spreads: Vec<f64>,
}

fn simulate_case(
    config: &CrowdDatasetConfig,
    ctx: &JobContext,
    split: CaseSplit,
    case: u64,
) -> Result<SimulatedCase, JobError> {
    let mut rng = ctx.rng(split.stream(case));
    let scenario = generate(&config.scenario, &mut rng).map_err(|err| JobError::Input(err.to_string()))?;
    let world_seed: u64 = rng.random();
    let mut world = scenario.into_world(config.world, world_seed);
    let n_humans = world.humans.len() as u64;
    let mut text =
        String::with_capacity((config.steps_per_case / config.record_stride + 1) as usize * 40 * world.humans.len());
    let (mut rows, mut group_spreads) = (0, Vec::new());
    for step in 0..=config.steps_per_case {
        if step > 0 {
            // The robot is parked out of the way: the dataset records humans only.
            world.step(super::geometry::Vec2::ZERO);
        }
        if step % config.record_stride != 0 {
            continue;
        }
        let frame = step / config.record_stride;
        world.group_spreads(&mut group_spreads);
        for (agent, human) in world.humans.iter().enumerate() {
            let (x, y) = (human.position.x, human.position.y);
            writeln!(text, "{case}\t{frame}\t{agent}\t{x:.4}\t{y:.4}\t{}", human.group)
                .expect("writing to a String cannot fail");
            rows += 1;
        }
    }
    Ok(SimulatedCase { text, rows, humans: n_humans, group_spreads })
}

/// Compact JSON with keys sorted at every level, independent of serde_json's map features.
fn sorted_json(value: &Value) -> String {
    fn sorted(value: &Value) -> Value {
        match value {
            Value::Object(map) => {
                let mut keys: Vec<&String> = map.keys().collect();
                keys.sort();
                let mut out = serde_json::Map::new();
                for key in keys {
                    out.insert(key.clone(), sorted(&map[key]));
                }
                Value::Object(out)
            }
            Value::Array(items) => Value::Array(items.iter().map(sorted).collect()),
            other => other.clone(),
        }
    }
    sorted(value).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::job::Registry;

    fn context(seed: u64, threads: usize, cache: &Path) -> JobContext {
        JobContext::local_in(seed, threads, None, cache.to_path_buf())
    }

    fn small() -> CrowdDatasetConfig {
        CrowdDatasetConfig { train_cases: 6, val_cases: 3, test_cases: 2, steps_per_case: 8, ..Default::default() }
    }

    fn temp_cache(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("relnav-dataset-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn files_are_byte_identical_for_the_same_config_and_seed_whatever_the_threads() {
        let (a, b) = (temp_cache("a"), temp_cache("b"));
        let (dir_a, cached_a) = write_dataset(&small(), &context(9, 1, &a)).expect("writes");
        let (dir_b, _) = write_dataset(&small(), &context(9, 2, &b)).expect("writes");
        assert!(!cached_a);
        for file in ["train.tsv", "val.tsv", "test.tsv", "meta.json"] {
            assert_eq!(std::fs::read(dir_a.join(file)).unwrap(), std::fs::read(dir_b.join(file)).unwrap(), "{file}");
        }
        let (dir_c, _) = write_dataset(&small(), &context(10, 1, &a)).expect("writes");
        assert_ne!(std::fs::read(dir_a.join("train.tsv")).unwrap(), std::fs::read(dir_c.join("train.tsv")).unwrap());
        let _ = (std::fs::remove_dir_all(&a), std::fs::remove_dir_all(&b));
    }

    #[test]
    fn rows_follow_the_documented_format() {
        let cache = temp_cache("format");
        let (dir, _) = write_dataset(&small(), &context(1, 1, &cache)).expect("writes");
        let text = std::fs::read_to_string(dir.join("train.tsv")).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("# relnav-crowd v1 dt=0.5"));
        let rows: Vec<(u64, u64, u64, f64, f64, u64)> = lines
            .map(|line| {
                let f: Vec<&str> = line.split('\t').collect();
                assert_eq!(f.len(), 6, "{line}");
                assert_eq!(f[3].split('.').nth(1).map(str::len), Some(4), "{line}");
                (
                    f[0].parse().unwrap(),
                    f[1].parse().unwrap(),
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                    f[4].parse().unwrap(),
                    f[5].parse().unwrap(),
                )
            })
            .collect();
        let keys: Vec<(u64, u64, u64)> = rows.iter().map(|r| (r.0, r.1, r.2)).collect();
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(keys, sorted);
        assert_eq!(rows.iter().map(|r| r.0).max(), Some(5));
        assert_eq!(rows.iter().map(|r| r.1).max(), Some(4));
        assert!(rows.iter().all(|r| r.5 < 5 && r.3.abs() < 8.0 && r.4.abs() < 8.0));
        let meta: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
        assert_eq!(meta["counts"]["train"]["rows"].as_u64(), Some(rows.len() as u64));
        // The crowd's cohesion is recorded with the data: groups of 2-5 stand within a
        // few metres of their centroid, never spread over the 12 m arena.
        let spread = &meta["counts"]["train"]["group_spread_m"];
        let (mean, p95) = (spread["mean"].as_f64().expect("mean"), spread["p95"].as_f64().expect("p95"));
        assert!(0.0 < mean && mean <= p95 && p95 < 3.0, "{spread}");
        assert_eq!(meta["seed"].as_u64(), Some(1));
        let _ = std::fs::remove_dir_all(&cache);
    }

    #[test]
    fn second_run_reuses_the_cache() {
        let cache = temp_cache("cache");
        let ctx = context(4, 1, &cache);
        let kind = Registry::standard();
        let kind = kind.get("crowd.dataset").expect("registered");
        let prepared =
            kind.prepare(&json!({ "train_cases": 2, "val_cases": 1, "test_cases": 1, "steps_per_case": 4 })).unwrap();
        let first = kind.run(&prepared.canonical, &ctx).expect("runs");
        let second = kind.run(&prepared.canonical, &ctx).expect("runs");
        assert_eq!(first.metrics["cached"], 0.0);
        assert_eq!(second.metrics["cached"], 1.0);
        assert_eq!(first.metrics["train_cases"], 2.0);
        assert!(first.metrics["train_rows"] >= 2.0 * 3.0 * 10.0);
        let _ = std::fs::remove_dir_all(&cache);
    }

    #[test]
    fn zero_stride_is_rejected() {
        let registry = Registry::standard();
        let err = registry.get("crowd.dataset").unwrap().prepare(&json!({ "record_stride": 0 })).unwrap_err();
        assert_eq!(err.field.as_deref(), Some("record_stride"));
    }
}
