//! `relnav export`: reads sweeps, their runs and every run those depend on from a
//! coordinator's REST API and writes them as a bundle (see the parent module's layout).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context as _, bail};
use serde_json::Value;

use super::series::{self, SERIES_FILE};
use super::{ArtifactChoice, BundleRun, BundleSweep, FORMAT, FORMAT_VERSION, MANIFEST, Manifest, Thinning, sorted};
use crate::client::ApiClient;

/// The metric points one series request asks for (the REST maximum).
const SERIES_PAGE: u32 = 500_000;

/// What an export (or a thinning) wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exported {
    /// Sweeps written.
    pub sweeps: usize,
    /// Runs written (the sweeps' and their dependencies').
    pub runs: usize,
    /// Files written besides the manifest, and their bytes.
    pub files: usize,
    /// Bytes of those files.
    pub bytes: u64,
}

impl Exported {
    /// What `manifest` lists besides itself.
    pub(super) fn of(manifest: &Manifest) -> Self {
        let files = manifest.runs.iter().flat_map(BundleRun::files);
        let (files, bytes) = files.fold((0, 0), |(count, bytes), file| (count + 1, bytes + file.bytes));
        Self { sweeps: manifest.sweeps.len(), runs: manifest.runs.len(), files, bytes }
    }
}

/// Writes the bundle of `sweeps` (ids) to `out`: a fresh folder, or one holding an
/// earlier bundle, which is replaced. `thinning` names artifacts that some run must
/// have: a name none has is refused before anything is written.
pub async fn export(
    client: &ApiClient,
    sweeps: &[i64],
    out: &Path,
    choice: ArtifactChoice,
    thinning: &Thinning,
) -> anyhow::Result<Exported> {
    let mut bundle_sweeps = Vec::with_capacity(sweeps.len());
    let mut wanted = BTreeSet::new();
    for &id in BTreeSet::from_iter(sweeps.iter().copied()).iter() {
        let sweep = read_sweep(client, id).await?;
        wanted.extend(sweep.runs.iter().copied());
        bundle_sweeps.push(sweep);
    }
    let details = read_runs_with_dependencies(client, wanted).await?;
    check_artifact_names(&details, thinning)?;
    prepare_dir(out)?;
    let mut runs = Vec::with_capacity(details.len());
    for (id, detail) in details {
        runs.push(write_run(client, out, id, detail, choice, thinning).await?);
    }
    let manifest = Manifest {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        relnav_version: env!("CARGO_PKG_VERSION").into(),
        artifacts: choice,
        thinning: thinning.clone(),
        sweeps: bundle_sweeps,
        runs,
    };
    write_manifest(out, &manifest)?;
    Ok(Exported::of(&manifest))
}

/// Writes `manifest` as `out/manifest.json`: pretty JSON, a final newline.
pub(super) fn write_manifest(out: &Path, manifest: &Manifest) -> anyhow::Result<()> {
    let mut text = serde_json::to_string_pretty(manifest).context("serialising the manifest")?;
    text.push('\n');
    std::fs::write(out.join(MANIFEST), text).with_context(|| format!("writing {}", out.join(MANIFEST).display()))
}

/// Makes `out` an empty folder: created, or cleared of an earlier bundle. A folder with
/// anything else in it is refused, so an export never deletes files it did not write.
pub(super) fn prepare_dir(out: &Path) -> anyhow::Result<()> {
    if !out.exists() {
        return std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()));
    }
    let entries: Vec<_> = std::fs::read_dir(out)
        .with_context(|| format!("reading {}", out.display()))?
        .map(|e| e.map(|e| e.file_name()))
        .collect::<Result<_, _>>()?;
    let ours = |name: &std::ffi::OsStr| name == MANIFEST || name == "runs";
    if entries.iter().any(|name| !ours(name)) {
        bail!("{} holds files that are not a bundle's: export into an empty or new folder", out.display());
    }
    if out.join("runs").exists() {
        std::fs::remove_dir_all(out.join("runs")).with_context(|| format!("clearing {}", out.display()))?;
    }
    Ok(())
}

async fn read_sweep(client: &ApiClient, id: i64) -> anyhow::Result<BundleSweep> {
    let view = client.get_json(&format!("/v1/sweeps/{id}")).await.with_context(|| format!("sweep {id}"))?;
    let mut runs: Vec<i64> = client.sweep_runs(id).await?.iter().filter_map(|run| run["id"].as_i64()).collect();
    runs.sort_unstable();
    Ok(BundleSweep {
        id,
        name: text(&view, "name")?,
        kind: text(&view, "kind")?,
        spec: sorted(view["spec"].clone()),
        created_at: view["created_at"].as_i64().context("a sweep without created_at")?,
        cancelled_at: view["cancelled_at"].as_i64(),
        runs,
    })
}

/// The details of `wanted` and, transitively, of every run they depend on, by id.
async fn read_runs_with_dependencies(
    client: &ApiClient,
    mut wanted: BTreeSet<i64>,
) -> anyhow::Result<BTreeMap<i64, Value>> {
    let mut details = BTreeMap::new();
    while let Some(id) = wanted.pop_first() {
        if details.contains_key(&id) {
            continue;
        }
        let detail = client.get_json(&format!("/v1/runs/{id}")).await.with_context(|| format!("run {id}"))?;
        for dependency in detail["depends_on"].as_array().into_iter().flatten().filter_map(Value::as_i64) {
            if !details.contains_key(&dependency) {
                wanted.insert(dependency);
            }
        }
        details.insert(id, detail);
    }
    Ok(details)
}

/// Refuses an artifact name of `thinning` that no run of `details` has.
fn check_artifact_names(details: &BTreeMap<i64, Value>, thinning: &Thinning) -> anyhow::Result<()> {
    let present: BTreeSet<&str> = details.values().flat_map(artifact_names).collect();
    match thinning.absent_name(&present) {
        Some(name) => bail!("--artifact {name}: no run of these sweeps has an artifact of that name"),
        None => Ok(()),
    }
}

fn artifact_names(detail: &Value) -> Vec<&str> {
    let mut names: Vec<&str> = detail["artifacts"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
    names.sort_unstable();
    names
}

async fn write_run(
    client: &ApiClient,
    out: &Path,
    id: i64,
    detail: Value,
    choice: ArtifactChoice,
    thinning: &Thinning,
) -> anyhow::Result<BundleRun> {
    let status = text(&detail, "status")?;
    let mut points = read_series(client, id).await?;
    if !choice.keeps_whole(&status) {
        thinning.thin_series(&mut points);
    }
    let series = match points.is_empty() {
        true => None,
        false => {
            Some(super::write_file(out, SERIES_FILE, &format!("runs/{id}/{SERIES_FILE}"), &series::encode(&points)?)?)
        }
    };
    let mut artifacts = Vec::new();
    let carried = |name: &&str| choice.carries(&status, name, thinning);
    for name in artifact_names(&detail).into_iter().filter(carried) {
        check_file_name(name)?;
        let bytes = client
            .get_bytes(&format!("/v1/runs/{id}/artifacts/{name}"))
            .await
            .with_context(|| format!("run {id}: artifact {name}"))?;
        artifacts.push(super::write_file(out, name, &format!("runs/{id}/{name}"), &bytes)?);
    }
    let mut depends_on: Vec<i64> =
        detail["depends_on"].as_array().into_iter().flatten().filter_map(Value::as_i64).collect();
    depends_on.sort_unstable();
    Ok(BundleRun {
        id,
        kind: text(&detail, "kind")?,
        config: sorted(detail["config"].clone()),
        config_hash: text(&detail, "config_hash")?,
        seed: detail["seed"].as_u64().context("a run without a seed")?,
        status,
        attempts: number(&detail, "attempts")?,
        max_attempts: number(&detail, "max_attempts")?,
        priority: detail["priority"].as_i64().context("a run without a priority")?,
        code_version: text(&detail, "code_version")?,
        created_at: detail["created_at"].as_i64().context("a run without created_at")?,
        finished_at: detail["finished_at"].as_i64(),
        last_error: detail["last_error"].as_str().map(str::to_owned),
        depends_on,
        attempts_log: sorted(detail["attempts_log"].clone()),
        result: (!detail["result"].is_null()).then(|| sorted(detail["result"].clone())),
        series,
        artifacts,
    })
}

/// Every metric point of run `id` as `(name, [(step, value)])`, names sorted, each
/// name's points in report order.
async fn read_series(client: &ApiClient, id: i64) -> anyhow::Result<BTreeMap<String, Vec<(u64, f64)>>> {
    let mut points: BTreeMap<String, Vec<(u64, f64)>> = BTreeMap::new();
    let mut after = 0i64;
    loop {
        let page = client
            .get_json(&format!("/v1/runs/{id}/series?after={after}&limit={SERIES_PAGE}"))
            .await
            .with_context(|| format!("run {id}: its metric series"))?;
        for series in page["series"].as_array().into_iter().flatten() {
            let name = text(series, "name")?;
            let steps = series["steps"].as_array().context("a series without steps")?;
            let values = series["values"].as_array().context("a series without values")?;
            let line = points.entry(name).or_default();
            for (step, value) in steps.iter().zip(values) {
                line.push((step.as_u64().context("a step")?, value.as_f64().context("a value")?));
            }
        }
        after = page["cursor"].as_i64().context("a series reply without a cursor")?;
        if page["more"].as_bool() != Some(true) {
            return Ok(points);
        }
    }
}

/// Artifact names come from the coordinator; one that is not a plain file name would
/// leave the run's folder, so it is refused.
fn check_file_name(name: &str) -> anyhow::Result<()> {
    match crate::run::is_artifact_name(name) {
        true => Ok(()),
        false => bail!("artifact name {name:?} is not a plain file name"),
    }
}

fn text(value: &Value, field: &str) -> anyhow::Result<String> {
    value[field].as_str().map(str::to_owned).with_context(|| format!("a reply without {field}"))
}

fn number(value: &Value, field: &str) -> anyhow::Result<u32> {
    value[field].as_u64().and_then(|n| u32::try_from(n).ok()).with_context(|| format!("a reply without {field}"))
}
