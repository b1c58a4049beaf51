//! Result bundles: a directory holding sweeps' runs (configs, attempts, results, metric
//! series, chosen artifacts) so that results outlive the coordinator that computed them.
//!
//! Layout: `manifest.json` (the [`Manifest`]) and, per run, `runs/ID/metrics.tsv.gz`
//! (the metric points as `step name value` lines, gzip without timestamps) and
//! `runs/ID/NAME` for each chosen artifact; every file is listed with its sha256 and size.
//! An export may thin the series and artifacts ([`Thinning`], recorded in the manifest).
//! The same database gives a byte-identical bundle: runs and sweeps in id order, object
//! keys sorted, nothing about the export itself (no time, no host) written.

pub mod check;
pub mod export;
pub mod files;
pub mod local;
pub mod series;
pub mod thin;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context as _;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sha2::{Digest, Sha256};

use crate::run::RunStatus;

/// The manifest's `format`.
pub const FORMAT: &str = "relnav-bundle";
/// The manifest's `format_version`: bumped when a reader of the old one would misread it.
pub const FORMAT_VERSION: u32 = 1;
/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";

/// Which artifacts a bundle carries, ordered from fewest to most.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ArtifactChoice {
    /// None: configs, results and metric series only.
    None,
    /// Those of succeeded runs, without their resume checkpoints (`checkpoint.last.*`).
    Final,
    /// Those of succeeded runs as `final`, and everything of unfinished (queued or
    /// leased) runs, unthinned, so that a campaign stopped midway resumes where it was.
    Resume,
    /// Every artifact of every run, the last checkpoints of unfinished runs included.
    All,
}

impl ArtifactChoice {
    /// Its name on the command line and in the manifest.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Final => "final",
            Self::Resume => "resume",
            Self::All => "all",
        }
    }

    /// Whether artifact `name` of a run in `status` is carried, `thinning`'s name filter
    /// applied.
    pub fn carries(self, status: &str, name: &str, thinning: &Thinning) -> bool {
        let succeeded = status == RunStatus::Succeeded.as_str();
        match self {
            Self::None => false,
            Self::Final => succeeded && !name.starts_with("checkpoint.last.") && thinning.carries(name),
            Self::Resume if succeeded => Self::Final.carries(status, name, thinning),
            Self::Resume => self.keeps_whole(status),
            Self::All => thinning.carries(name),
        }
    }

    /// Whether a run in `status` is carried whole: every artifact and every metric point,
    /// whatever the thinning, because a worker resuming it reads what it had written
    /// (the best policy so far beside the last checkpoint) and appends to its series.
    pub fn keeps_whole(self, status: &str) -> bool {
        self == Self::Resume && status.parse::<RunStatus>().is_ok_and(|status| !status.is_terminal())
    }
}

/// How an export thins what it carries, to keep bundles small enough to commit. The
/// results, configs and attempts are never thinned; the tables read only those.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thinning {
    /// Each metric name keeps at most this many points, evenly spaced by report order,
    /// its first and last among them (at least 2); not in runs kept whole
    /// ([`ArtifactChoice::keeps_whole`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series_max_points: Option<u32>,
    /// Of the artifacts `artifacts` chooses, only those with these names, sorted (runs
    /// kept whole keep all theirs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub artifact_names: Option<Vec<String>>,
}

impl Thinning {
    /// Whether it leaves nothing out.
    pub fn keeps_all(&self) -> bool {
        self.series_max_points.is_none() && self.artifact_names.is_none()
    }

    /// Whether artifact `name` passes the name filter.
    pub fn carries(&self, name: &str) -> bool {
        self.artifact_names.as_ref().is_none_or(|names| names.iter().any(|n| n == name))
    }

    /// The first name of the filter that is not among `present` (a typo would otherwise
    /// drop every artifact without a word).
    pub fn absent_name(&self, present: &BTreeSet<&str>) -> Option<&str> {
        self.artifact_names.iter().flatten().map(String::as_str).find(|name| !present.contains(name))
    }

    /// Each metric's points cut to `series_max_points`, when it is set.
    pub fn thin_series(&self, points: &mut BTreeMap<String, Vec<(u64, f64)>>) {
        if let Some(max) = self.series_max_points {
            points.values_mut().for_each(|line| *line = series::thin(line, max as usize));
        }
    }
}

/// What a bundle holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The exporting relnav's package version.
    pub relnav_version: String,
    /// The artifacts chosen.
    pub artifacts: ArtifactChoice,
    /// What the export left out of series and artifacts; absent when it left out nothing.
    #[serde(default, skip_serializing_if = "Thinning::keeps_all")]
    pub thinning: Thinning,
    /// The sweeps, in id order.
    pub sweeps: Vec<BundleSweep>,
    /// Their runs and every run those depend on, in id order.
    pub runs: Vec<BundleRun>,
}

/// A sweep as submitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleSweep {
    /// Its id on the exporting coordinator.
    pub id: i64,
    /// Its name.
    pub name: String,
    /// Its job kind.
    pub kind: String,
    /// The spec as submitted.
    pub spec: Value,
    /// When it was submitted, ms since the epoch.
    pub created_at: i64,
    /// When it was cancelled, if it was.
    pub cancelled_at: Option<i64>,
    /// Its runs' ids (on the exporting coordinator), in id order.
    pub runs: Vec<i64>,
}

/// A run with everything stored about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleRun {
    /// Its id on the exporting coordinator.
    pub id: i64,
    /// Its job kind.
    pub kind: String,
    /// The canonical config.
    pub config: Value,
    /// The config hash it is deduplicated on.
    pub config_hash: String,
    /// Its seed.
    pub seed: u64,
    /// Its status when exported (`queued`, `leased`, `succeeded`, ...).
    pub status: String,
    /// Attempts made.
    pub attempts: u32,
    /// Attempts allowed.
    pub max_attempts: u32,
    /// Its priority.
    pub priority: i64,
    /// The code version that queued it.
    pub code_version: String,
    /// When it was queued, ms since the epoch.
    pub created_at: i64,
    /// When it ended, if it did.
    pub finished_at: Option<i64>,
    /// The last error, if any.
    pub last_error: Option<String>,
    /// Runs it waits for (exporting coordinator's ids; all in the bundle).
    pub depends_on: Vec<i64>,
    /// Its attempts, oldest first, as the coordinator reports them (worker names, times).
    pub attempts_log: Value,
    /// Its result, once succeeded.
    pub result: Option<Value>,
    /// Its metric points, when it has any.
    pub series: Option<BundleFile>,
    /// The chosen artifacts, by name.
    pub artifacts: Vec<BundleFile>,
}

impl BundleRun {
    /// Its files: the series, then the artifacts.
    pub fn files(&self) -> impl Iterator<Item = &BundleFile> {
        self.series.iter().chain(&self.artifacts)
    }
}

/// A file of the bundle.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleFile {
    /// Its name (an artifact's name, or `metrics.tsv.gz`).
    pub name: String,
    /// Its path relative to the bundle directory, `/`-separated.
    pub path: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// Its sha256, hex.
    pub sha256: String,
}

/// `value` with every object's keys in sorted order, whatever map serde_json was built
/// with, so equal values always print the same bytes.
pub fn sorted(value: Value) -> Value {
    match value {
        Value::Object(map) => {
            let mut entries: Vec<(String, Value)> = map.into_iter().collect();
            entries.sort_by(|a, b| a.0.cmp(&b.0));
            Value::Object(entries.into_iter().map(|(k, v)| (k, sorted(v))).collect())
        }
        Value::Array(items) => Value::Array(items.into_iter().map(sorted).collect()),
        other => other,
    }
}

/// Writes `bytes` to `dir/path` (creating folders) and describes the file.
pub fn write_file(dir: &Path, name: &str, path: &str, bytes: &[u8]) -> anyhow::Result<BundleFile> {
    let full = dir.join(path);
    if let Some(parent) = full.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    }
    std::fs::write(&full, bytes).with_context(|| format!("writing {}", full.display()))?;
    Ok(BundleFile {
        name: name.to_owned(),
        path: path.to_owned(),
        bytes: bytes.len() as u64,
        sha256: hex::encode(Sha256::digest(bytes)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(thinning: Thinning) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            relnav_version: "0".into(),
            artifacts: ArtifactChoice::Final,
            thinning,
            sweeps: Vec::new(),
            runs: Vec::new(),
        }
    }

    #[test]
    fn thinning_is_written_only_when_an_export_left_something_out_and_reads_back() {
        let full = serde_json::to_value(manifest(Thinning::default())).unwrap();
        assert!(full.get("thinning").is_none(), "{full}");
        let thinning = Thinning { series_max_points: Some(500), artifact_names: Some(vec!["policy.best.bpk".into()]) };
        let text = serde_json::to_string(&manifest(thinning.clone())).unwrap();
        let back: Manifest = serde_json::from_str(&text).unwrap();
        assert_eq!(back.thinning, thinning);
        assert!(back.thinning.carries("policy.best.bpk") && !back.thinning.carries("policy.final.bpk"));
        assert!(Thinning::default().carries("anything.bin"));
    }

    #[test]
    fn artifact_choices_are_ordered_by_what_they_carry_and_named_as_serde_names_them() {
        use ArtifactChoice::{All, Final, Resume};
        const NONE: ArtifactChoice = ArtifactChoice::None;
        assert!(NONE < Final && Final < Resume && Resume < All);
        for choice in [NONE, Final, Resume, All] {
            assert_eq!(serde_json::to_value(choice).unwrap(), serde_json::json!(choice.name()));
        }
    }

    /// Every choice against every status, with and without a name filter: `resume` is
    /// `final` for finished runs and carries unfinished ones whole, filter or not.
    #[test]
    fn each_choice_carries_what_its_doc_says() {
        use ArtifactChoice::{All, Final, Resume};
        const NONE: ArtifactChoice = ArtifactChoice::None;
        let policy_only = Thinning { artifact_names: Some(vec!["policy.best.bpk".into()]), ..Thinning::default() };
        let names = ["policy.best.bpk", "checkpoint.last.bpk"];
        let carried = |choice: ArtifactChoice, status: &str, thinning: &Thinning| -> Vec<&str> {
            names.into_iter().filter(|name| choice.carries(status, name, thinning)).collect()
        };
        let unfiltered = Thinning::default();
        for thinning in [&unfiltered, &policy_only] {
            assert!(RunStatus::ALL.iter().all(|status| carried(NONE, status.as_str(), thinning).is_empty()));
            assert_eq!(carried(Final, "succeeded", thinning), ["policy.best.bpk"]);
            assert_eq!(carried(Resume, "succeeded", thinning), ["policy.best.bpk"]);
            for unfinished in ["queued", "leased"] {
                assert!(carried(Final, unfinished, thinning).is_empty());
                assert_eq!(carried(Resume, unfinished, thinning), names, "{unfinished}");
                assert!(Resume.keeps_whole(unfinished) && !All.keeps_whole(unfinished));
            }
            for ended in ["failed", "dead", "cancelled"] {
                assert!(carried(Final, ended, thinning).is_empty() && carried(Resume, ended, thinning).is_empty());
                assert!(!Resume.keeps_whole(ended));
            }
        }
        assert!(!Resume.keeps_whole("succeeded"));
        assert_eq!(carried(All, "leased", &unfiltered), names);
        assert_eq!(carried(All, "leased", &policy_only), ["policy.best.bpk"]);
    }
}
