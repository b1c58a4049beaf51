//! Checking a whole bundle before anything of it is stored: its format, every file's size
//! and sha256, every kind and config against this build, dependencies inside the bundle.
//!
//! The result, a [`CheckedBundle`], holds the runs in dependency order with this build's
//! prepared configs, their attempts and their files' bytes: an import only writes it.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use relnav_worker::job::{ArtifactRef, Prepared, Registry};
use serde_json::Value;
use sha2::{Digest, Sha256};

use super::series::{self, Point, SERIES_FILE};
use super::{BundleFile, BundleRun, BundleSweep, FORMAT, FORMAT_VERSION, Manifest};
use crate::run::{AttemptView, RunStatus, config_hash, is_artifact_name};
use crate::sweep::SweepSpec;

/// What one bundle may hold, checked before any of its files is read whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Runs (as many as one submission may queue).
    pub max_runs: usize,
    /// Bytes of the manifest.
    pub max_manifest_bytes: u64,
    /// Bytes of all other files together.
    pub max_file_bytes: u64,
    /// Metric points of one run (a 2e7-step nav.train logs about 580,000).
    pub max_points_per_run: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self { max_runs: 1000, max_manifest_bytes: 32 << 20, max_file_bytes: 128 << 20, max_points_per_run: 2_000_000 }
    }
}

impl Limits {
    /// The largest import request body: the files base64-encoded, the manifest, slack.
    pub fn max_request_bytes(&self) -> usize {
        usize::try_from(self.max_file_bytes.div_ceil(3) * 4 + self.max_manifest_bytes + (1 << 20)).unwrap_or(usize::MAX)
    }
}

/// A bundle refused: one line saying what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BundleError(pub String);

fn refuse(message: impl Into<String>) -> BundleError {
    BundleError(message.into())
}

/// A bundle every part of which this build accepts.
#[derive(Debug)]
pub struct CheckedBundle {
    /// The sweeps, in the bundle's order.
    pub sweeps: Vec<CheckedSweep>,
    /// The runs, every run after the runs it depends on.
    pub runs: Vec<CheckedRun>,
}

/// A sweep whose spec this build reads.
#[derive(Debug)]
pub struct CheckedSweep {
    /// As exported.
    pub source: BundleSweep,
    /// Its spec, parsed.
    pub spec: SweepSpec,
}

/// A run whose kind and config this build accepts.
#[derive(Debug)]
pub struct CheckedRun {
    /// As exported.
    pub source: BundleRun,
    /// The status it is stored with: its exported one, `leased` read as `queued` (its
    /// attempt does not run here), and `cancelled` for an unfinished run of another
    /// revision of its kind, which this build cannot resume.
    pub status: RunStatus,
    /// The error it is stored with: its exported one, or why it was cancelled here.
    pub last_error: Option<String>,
    /// Its config as this build prepares it (canonical form, revision, inputs).
    pub prepared: Prepared,
    /// Whether this build hashes the config as the exporter did: false for a run of an
    /// earlier revision of its kind, which is kept as a record under its own hash.
    pub same_revision: bool,
    /// The cores it asks for: its sweep's `requires`, else its kind's.
    pub requires_cpus: u32,
    /// Its attempts, oldest first.
    pub attempts: Vec<AttemptView>,
    /// Its metric points, in file order.
    pub points: Vec<Point>,
    /// Its artifacts: name, bytes, sha256.
    pub artifacts: Vec<(String, Vec<u8>, String)>,
}

/// The outcomes an attempt may have (`running` is stored as `lost`: it does not run here).
const OUTCOMES: [&str; 6] = ["running", "succeeded", "failed", "lost", "cancelled", "released"];

/// Checks `manifest` and `files` (path within the bundle -> bytes) whole: any fault
/// refuses the bundle. Every file the manifest names must be there with its size and
/// sha256, and no other.
pub fn check(
    manifest: Manifest,
    mut files: BTreeMap<String, Vec<u8>>,
    registry: &Registry,
    limits: &Limits,
) -> Result<CheckedBundle, BundleError> {
    check_header(&manifest, limits)?;
    let Manifest { sweeps, runs, .. } = manifest;
    let sweeps = sweeps.into_iter().map(|sweep| check_sweep(sweep, &runs)).collect::<Result<Vec<_>, _>>()?;
    let ids: BTreeSet<i64> = runs.iter().map(|run| run.id).collect();
    let mut checked = Vec::with_capacity(runs.len());
    for run in runs {
        let requires = sweeps.iter().find(|sweep| sweep.source.runs.contains(&run.id)).and_then(|s| s.spec.requires);
        checked.push(check_run(run, &ids, &mut files, registry, limits, requires.map(|r| r.cpus))?);
    }
    if let Some(path) = files.keys().next() {
        return Err(refuse(format!("file {path:?} is not in the manifest")));
    }
    Ok(CheckedBundle { sweeps, runs: in_dependency_order(checked)? })
}

fn check_header(manifest: &Manifest, limits: &Limits) -> Result<(), BundleError> {
    if manifest.format != FORMAT {
        return Err(refuse(format!("format {:?} is not {FORMAT:?}", manifest.format)));
    }
    if manifest.format_version != FORMAT_VERSION {
        return Err(refuse(format!(
            "format_version {} is not the one this relnav reads ({FORMAT_VERSION})",
            manifest.format_version
        )));
    }
    if limits.max_runs < manifest.runs.len() {
        return Err(refuse(format!("{} runs: a bundle holds at most {}", manifest.runs.len(), limits.max_runs)));
    }
    if let Some(id) = first_repeat(manifest.runs.iter().map(|run| run.id)) {
        return Err(refuse(format!("run {id} is listed twice")));
    }
    if let Some(id) = first_repeat(manifest.sweeps.iter().map(|sweep| sweep.id)) {
        return Err(refuse(format!("sweep {id} is listed twice")));
    }
    Ok(())
}

fn first_repeat(ids: impl Iterator<Item = i64>) -> Option<i64> {
    let mut seen = BTreeSet::new();
    ids.into_iter().find(|&id| !seen.insert(id))
}

fn check_sweep(source: BundleSweep, runs: &[BundleRun]) -> Result<CheckedSweep, BundleError> {
    let at = format!("sweep {}", source.id);
    let spec: SweepSpec =
        serde_json::from_value(source.spec.clone()).map_err(|err| refuse(format!("{at}: its spec: {err}")))?;
    if spec.name != source.name || spec.kind != source.kind {
        return Err(refuse(format!("{at}: its spec names another sweep ({:?}, {})", spec.name, spec.kind)));
    }
    for id in &source.runs {
        match runs.iter().find(|run| run.id == *id) {
            None => return Err(refuse(format!("{at} lists run {id}, which the bundle does not hold"))),
            Some(run) if run.kind != source.kind => {
                return Err(refuse(format!("{at} is a {} sweep; its run {id} is {}", source.kind, run.kind)));
            }
            Some(_) => {}
        }
    }
    if let Some(id) = first_repeat(source.runs.iter().copied()) {
        return Err(refuse(format!("{at} lists run {id} twice")));
    }
    Ok(CheckedSweep { source, spec })
}

fn check_run(
    source: BundleRun,
    ids: &BTreeSet<i64>,
    files: &mut BTreeMap<String, Vec<u8>>,
    registry: &Registry,
    limits: &Limits,
    sweep_cpus: Option<u32>,
) -> Result<CheckedRun, BundleError> {
    let at = format!("run {}", source.id);
    let kind = registry
        .get(&source.kind)
        .ok_or_else(|| refuse(format!("{at}: kind {:?} is not one this build runs", source.kind)))?;
    let prepared = kind.prepare(&source.config).map_err(|err| refuse(format!("{at}: its config: {err}")))?;
    let same_revision = config_hash(&source.kind, prepared.revision, &prepared.canonical_text) == source.config_hash;
    let status = imported_status(&source.status).ok_or_else(|| refuse(format!("{at}: status {:?}", source.status)))?;
    let (status, last_error) = match same_revision || status.is_terminal() {
        true => (status, source.last_error.clone()),
        false => (RunStatus::Cancelled, Some(stale_note(&source))),
    };
    i64::try_from(source.seed).map_err(|_| refuse(format!("{at}: seed {} is above 2^63", source.seed)))?;
    if source.max_attempts == 0 {
        return Err(refuse(format!("{at}: max_attempts is 0; a run has at least one")));
    }
    check_links(&at, &source, &prepared, ids)?;
    let attempts = check_attempts(&at, &source, status)?;
    let points = match &source.series {
        None => Vec::new(),
        Some(file) => {
            check_path(&at, source.id, file, SERIES_FILE)?;
            let bytes = take_file(&at, file, files)?;
            series::decode(&bytes, limits.max_points_per_run)
                .map_err(|err| refuse(format!("{at}: {}: {err}", file.path)))?
        }
    };
    let mut artifacts = Vec::with_capacity(source.artifacts.len());
    for file in &source.artifacts {
        if !is_artifact_name(&file.name) || file.name == SERIES_FILE {
            return Err(refuse(format!("{at}: {:?} is not an artifact name", file.name)));
        }
        if artifacts.iter().any(|(name, _, _)| *name == file.name) {
            return Err(refuse(format!("{at}: artifact {} is listed twice", file.name)));
        }
        check_path(&at, source.id, file, &file.name)?;
        artifacts.push((file.name.clone(), take_file(&at, file, files)?, file.sha256.clone()));
    }
    let requires_cpus = sweep_cpus.unwrap_or(prepared.requires.cpus);
    Ok(CheckedRun { source, status, last_error, prepared, same_revision, requires_cpus, attempts, points, artifacts })
}

/// Why an unfinished run of another revision is stored cancelled: its record and state
/// stay readable (tables, plots), but only the build that exported it can go on with it.
fn stale_note(source: &BundleRun) -> String {
    format!(
        "exported {} by relnav {}, whose {} hashes its config differently (the kind's revision or \
         defaults changed since): this build cannot resume it; import the bundle with that relnav to go on",
        source.status, source.code_version, source.kind
    )
}

/// The status a run is stored with here.
fn imported_status(text: &str) -> Option<RunStatus> {
    match text.parse().ok()? {
        RunStatus::Leased => Some(RunStatus::Queued),
        status => Some(status),
    }
}

/// Its dependencies are in the bundle, and every run its config reads is one of them.
fn check_links(at: &str, source: &BundleRun, prepared: &Prepared, ids: &BTreeSet<i64>) -> Result<(), BundleError> {
    if let Some(id) = first_repeat(source.depends_on.iter().copied()) {
        return Err(refuse(format!("{at} lists dependency {id} twice")));
    }
    if let Some(id) = source.depends_on.iter().find(|id| !ids.contains(id)) {
        return Err(refuse(format!("{at} depends on run {id}, which the bundle does not hold")));
    }
    for input in &prepared.inputs {
        match &input.reference {
            ArtifactRef::Run { run, .. } if !source.depends_on.contains(run) => {
                return Err(refuse(format!("{at}: {} reads run {run}, which it does not depend on", input.field)));
            }
            ArtifactRef::Alias { .. } => {
                return Err(refuse(format!("{at}: {} names an alias; a bundle's configs name runs", input.field)));
            }
            _ => {}
        }
    }
    Ok(())
}

fn check_attempts(at: &str, source: &BundleRun, status: RunStatus) -> Result<Vec<AttemptView>, BundleError> {
    let attempts: Vec<AttemptView> = serde_json::from_value(source.attempts_log.clone())
        .map_err(|err| refuse(format!("{at}: its attempts_log: {err}")))?;
    if let Some(attempt) = attempts.iter().find(|attempt| !OUTCOMES.contains(&attempt.outcome.as_str())) {
        return Err(refuse(format!("{at}: attempt {} has outcome {:?}", attempt.number, attempt.outcome)));
    }
    let succeeded = attempts.iter().filter(|attempt| attempt.outcome == "succeeded").count();
    match (status, succeeded, &source.result) {
        (RunStatus::Succeeded, 1, Some(Value::Object(_))) => Ok(attempts),
        (RunStatus::Succeeded, _, _) => {
            Err(refuse(format!("{at} succeeded, so it needs one succeeded attempt and a result object")))
        }
        (_, 0, None) => Ok(attempts),
        _ => Err(refuse(format!("{at} is {}, yet it holds a result or a succeeded attempt", source.status))),
    }
}

/// A file of run `id` lives at `runs/ID/NAME`: nothing else, so no path leaves the bundle.
fn check_path(at: &str, id: i64, file: &BundleFile, name: &str) -> Result<(), BundleError> {
    let expected = format!("runs/{id}/{name}");
    match file.path == expected && file.name == name {
        true => Ok(()),
        false => Err(refuse(format!("{at}: file path {:?} is not {expected:?}", file.path))),
    }
}

/// Removes `file`'s bytes from `files`, checking its size and sha256.
fn take_file(at: &str, file: &BundleFile, files: &mut BTreeMap<String, Vec<u8>>) -> Result<Vec<u8>, BundleError> {
    let bytes = files.remove(&file.path).ok_or_else(|| refuse(format!("{at}: {} is missing", file.path)))?;
    check_file(at, file, &bytes)?;
    Ok(bytes)
}

/// Whether `bytes` are `file` as the manifest lists it: its size and sha256.
pub(super) fn check_file(at: &str, file: &BundleFile, bytes: &[u8]) -> Result<(), BundleError> {
    if bytes.len() as u64 != file.bytes {
        return Err(refuse(format!(
            "{at}: {} holds {} bytes, not {} (truncated?)",
            file.path,
            bytes.len(),
            file.bytes
        )));
    }
    if hex::encode(Sha256::digest(bytes)) != file.sha256 {
        return Err(refuse(format!("{at}: {} does not match its sha256 (altered?)", file.path)));
    }
    Ok(())
}

/// The runs with every run after those it depends on (Kahn's order, ids breaking ties);
/// a cycle is refused.
fn in_dependency_order(runs: Vec<CheckedRun>) -> Result<Vec<CheckedRun>, BundleError> {
    let mut waiting: HashMap<i64, usize> =
        runs.iter().map(|run| (run.source.id, run.source.depends_on.len())).collect();
    let mut by_id: BTreeMap<i64, CheckedRun> = runs.into_iter().map(|run| (run.source.id, run)).collect();
    let mut ready: BTreeSet<i64> = waiting.iter().filter(|&(_, &n)| n == 0).map(|(&id, _)| id).collect();
    let mut ordered = Vec::with_capacity(by_id.len());
    while let Some(id) = ready.pop_first() {
        for (other, run) in &by_id {
            if run.source.depends_on.contains(&id) {
                let left = waiting.get_mut(other).expect("every run is counted");
                *left -= 1;
                if *left == 0 {
                    ready.insert(*other);
                }
            }
        }
        ordered.push(by_id.remove(&id).expect("a ready run is unordered"));
    }
    match by_id.keys().next() {
        None => Ok(ordered),
        Some(id) => Err(refuse(format!("run {id} depends on itself through its dependencies"))),
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;
    use crate::bundle::ArtifactChoice;

    fn run(id: i64, depends_on: Vec<i64>) -> BundleRun {
        BundleRun {
            id,
            kind: "test.sleep".into(),
            config: json!({ "value": id }),
            config_hash: String::new(),
            seed: 0,
            status: "succeeded".into(),
            attempts: 1,
            max_attempts: 1,
            priority: 0,
            code_version: "test".into(),
            created_at: 0,
            finished_at: Some(1),
            last_error: None,
            depends_on,
            attempts_log: json!([{ "number": 1, "worker_id": "w", "worker_name": "host", "code_version": "test",
                "outcome": "succeeded", "error": null, "started_at": 0, "ended_at": 1 }]),
            result: Some(json!({ "metrics": {} })),
            series: None,
            artifacts: Vec::new(),
        }
    }

    fn manifest(runs: Vec<BundleRun>) -> Manifest {
        Manifest {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            relnav_version: "0".into(),
            artifacts: ArtifactChoice::None,
            thinning: Default::default(),
            sweeps: Vec::new(),
            runs,
        }
    }

    fn checked(runs: Vec<BundleRun>, files: BTreeMap<String, Vec<u8>>) -> Result<CheckedBundle, BundleError> {
        check(manifest(runs), files, &Registry::with_test_kinds(), &Limits::default())
    }

    #[test]
    fn runs_come_after_the_runs_they_depend_on() {
        let bundle = checked(vec![run(1, vec![3]), run(2, vec![1, 3]), run(3, vec![])], BTreeMap::new()).unwrap();
        let order: Vec<i64> = bundle.runs.iter().map(|run| run.source.id).collect();
        assert_eq!(order, [3, 1, 2]);
        assert!(bundle.runs.iter().all(|run| !run.same_revision), "an empty hash is never this build's");
    }

    #[test]
    fn an_unfinished_run_of_another_revision_is_kept_cancelled_with_the_reason() {
        let mut unfinished = run(1, vec![]);
        unfinished.status = "queued".into();
        unfinished.result = None;
        unfinished.attempts_log = json!([]);
        unfinished.attempts = 0;
        unfinished.finished_at = None;
        let bundle = checked(vec![unfinished], BTreeMap::new()).expect("readable");
        let kept = &bundle.runs[0];
        assert_eq!(kept.status, RunStatus::Cancelled);
        let note = kept.last_error.as_deref().expect("a reason");
        assert!(note.contains("exported queued") && note.contains("cannot resume it"), "{note}");
    }

    #[test]
    fn a_dependency_cycle_a_stray_file_and_a_bad_attempt_are_refused() {
        let cycle = checked(vec![run(1, vec![2]), run(2, vec![1])], BTreeMap::new()).unwrap_err();
        assert_eq!(cycle.0, "run 1 depends on itself through its dependencies");
        let stray = BTreeMap::from([("runs/1/x".to_owned(), vec![1u8])]);
        assert_eq!(checked(vec![run(1, vec![])], stray).unwrap_err().0, "file \"runs/1/x\" is not in the manifest");
        let mut no_result = run(1, vec![]);
        no_result.result = None;
        assert!(checked(vec![no_result], BTreeMap::new()).unwrap_err().0.contains("needs one succeeded attempt"));
    }
}
