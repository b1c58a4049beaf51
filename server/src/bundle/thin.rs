//! `relnav thin`: a bundle rewritten with fewer artifacts or coarser metric series, as
//! `relnav export` with those options would have written it from the same database.
//!
//! Everything else (sweeps, configs, statuses, attempts, results) is copied as it is,
//! so a committed bundle shrinks without passing through a coordinator, which would
//! read runs of earlier revisions of their kinds differently.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::bail;

use super::check::{Limits, check_file};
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
    let runs = manifest.runs.iter().map(|run| thin_run(out, run, &files, choice, &thinning));
    let runs = runs.collect::<anyhow::Result<_>>()?;
    let thinned = Manifest { artifacts: choice, thinning, runs, ..manifest };
    write_manifest(out, &thinned)?;
    Ok(Exported::of(&thinned))
}

fn same_folder(dir: &Path, out: &Path) -> bool {
    match (dir.canonicalize(), out.canonicalize()) {
        (Ok(dir), Ok(out)) => dir == out,
        _ => false,
    }
}

/// Every file's size and sha256 against the manifest's, as an import checks them (the
/// reader read exactly the files the manifest names).
fn check_hashes(dir: &Path, manifest: &Manifest, files: &BTreeMap<String, Vec<u8>>) -> anyhow::Result<()> {
    let at = dir.display().to_string();
    for file in manifest.runs.iter().flat_map(BundleRun::files) {
        check_file(&at, file, &files[&file.path])?;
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
    if let Some(wanted) = asked.absent_name(&carried) {
        bail!("--artifact {wanted}: no run of the bundle carries an artifact of that name");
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
        Some(file) if choice.keeps_whole(&run.status) => {
            Some(super::write_file(out, SERIES_FILE, &file.path, &files[&file.path])?)
        }
        Some(file) => Some(thin_series(out, run.id, &files[&file.path], thinning)?),
    };
    let mut artifacts = Vec::new();
    for file in &run.artifacts {
        if choice.carries(&run.status, &file.name, thinning) {
            artifacts.push(super::write_file(out, &file.name, &file.path, &files[&file.path])?);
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
    thinning.thin_series(&mut lines);
    super::write_file(out, SERIES_FILE, &format!("runs/{id}/{SERIES_FILE}"), &series::encode(&lines)?)
}
