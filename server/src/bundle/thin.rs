//! `relnav thin`: a bundle rewritten with fewer artifacts or coarser metric series, as
//! `relnav export` with those options would have written it from the same database.
//!
//! Everything else (sweeps, configs, statuses, attempts, results) is copied as it is,
//! so a committed bundle shrinks without passing through a coordinator, which would
//! read runs of earlier revisions of their kinds differently.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context as _, bail};
use sha2::{Digest, Sha256};

use super::check::Limits;
use super::export::{Exported, prepare_dir, write_manifest};
use super::series::{self, SERIES_FILE};
use super::{ArtifactChoice, BundleFile, BundleRun, Manifest, Thinning, files};

/// Writes the bundle at `dir`, thinned, to `out` (another folder: new, empty or an
/// earlier bundle). `choice` (the bundle's own when `None`) and `thinning` may only
/// narrow what the bundle carries. A bundle whose series are already thinned is thinned
/// again from what it holds.
pub fn thin(dir: &Path, out: &Path, choice: Option<ArtifactChoice>, thinning: &Thinning) -> anyhow::Result<Exported> {
    if same_folder(dir, out) {
        bail!("--out {}: the thinned bundle goes to another folder than the bundle", out.display());
    }
    let (manifest, files) = files::read_dir(dir, &Limits::default())?;
    check_hashes(dir, &manifest, &files)?;
    let choice = choice.unwrap_or(manifest.artifacts);
    let thinning = narrowed(&manifest, choice, thinning)?;
    prepare_dir(out)?;
    let mut runs = Vec::with_capacity(manifest.runs.len());
    let (mut count, mut bytes) = (0, 0);
    for run in &manifest.runs {
        let run = thin_run(out, run, &files, choice, &thinning)?;
        for file in run.series.iter().chain(&run.artifacts) {
            count += 1;
            bytes += file.bytes;
        }
        runs.push(run);
    }
    let thinned = Manifest { artifacts: choice, thinning, runs, ..manifest };
    write_manifest(out, &thinned)?;
    Ok(Exported { sweeps: thinned.sweeps.len(), runs: thinned.runs.len(), files: count, bytes })
}

fn same_folder(dir: &Path, out: &Path) -> bool {
    match (dir.canonicalize(), out.canonicalize()) {
        (Ok(dir), Ok(out)) => dir == out,
        _ => false,
    }
}

/// Every file's sha256 against the manifest's (the reader checked sizes and paths).
fn check_hashes(dir: &Path, manifest: &Manifest, files: &BTreeMap<String, Vec<u8>>) -> anyhow::Result<()> {
    for file in manifest.runs.iter().flat_map(|run| run.series.iter().chain(&run.artifacts)) {
        let bytes = files.get(&file.path).with_context(|| format!("{}: {} is missing", dir.display(), file.path))?;
        if hex::encode(Sha256::digest(bytes)) != file.sha256 {
            bail!("{}: {} does not match its sha256 (altered?)", dir.display(), file.path);
        }
    }
    Ok(())
}

/// The thinning of the result: the bundle's own and `asked` together. Asking for
/// artifacts the bundle does not carry is refused, since a thinned bundle cannot hold
/// more than its source.
fn narrowed(manifest: &Manifest, choice: ArtifactChoice, asked: &Thinning) -> anyhow::Result<Thinning> {
    if manifest.artifacts < choice {
        bail!("--artifacts {}: the bundle carries only `{}`", choice.name(), manifest.artifacts.name());
    }
    let carried: BTreeSet<&str> =
        manifest.runs.iter().flat_map(|run| &run.artifacts).map(|file| file.name.as_str()).collect();
    for wanted in asked.artifact_names.iter().flatten() {
        if !carried.contains(wanted.as_str()) {
            bail!("--artifact {wanted}: no run of the bundle carries an artifact of that name");
        }
    }
    let artifact_names = match (&manifest.thinning.artifact_names, &asked.artifact_names) {
        (Some(own), Some(wanted)) => Some(wanted.iter().filter(|name| own.contains(name)).cloned().collect()),
        (own, wanted) => wanted.clone().or_else(|| own.clone()),
    };
    let series_max_points = match (manifest.thinning.series_max_points, asked.series_max_points) {
        (Some(own), Some(wanted)) => Some(own.min(wanted)),
        (own, wanted) => wanted.or(own),
    };
    Ok(Thinning { series_max_points, artifact_names })
}

fn thin_run(
    out: &Path,
    run: &BundleRun,
    files: &BTreeMap<String, Vec<u8>>,
    choice: ArtifactChoice,
    thinning: &Thinning,
) -> anyhow::Result<BundleRun> {
    let series = match &run.series {
        None => None,
        Some(file) => Some(thin_series(out, run.id, &files[&file.path], thinning)?),
    };
    let mut artifacts = Vec::new();
    for file in &run.artifacts {
        if choice.carries(&run.status, &file.name) && thinning.carries(&file.name) {
            artifacts.push(copy(out, file, &files[&file.path])?);
        }
    }
    Ok(BundleRun { series, artifacts, ..run.clone() })
}

/// The series file of run `id`, each name's points thinned, re-encoded as export does.
fn thin_series(out: &Path, id: i64, gzip: &[u8], thinning: &Thinning) -> anyhow::Result<BundleFile> {
    let points = series::decode(gzip, Limits::default().max_points_per_run)
        .map_err(|err| anyhow::anyhow!("run {id}: {SERIES_FILE}: {err}"))?;
    let mut lines: BTreeMap<String, Vec<(u64, f64)>> = BTreeMap::new();
    for (step, name, value) in points {
        lines.entry(name).or_default().push((step, value));
    }
    if let Some(max) = thinning.series_max_points {
        lines.values_mut().for_each(|line| *line = series::thin(line, max as usize));
    }
    super::write_file(out, SERIES_FILE, &format!("runs/{id}/{SERIES_FILE}"), &series::encode(&lines)?)
}

fn copy(out: &Path, file: &BundleFile, bytes: &[u8]) -> anyhow::Result<BundleFile> {
    super::write_file(out, &file.name, &file.path, bytes)
}
