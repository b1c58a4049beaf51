//! `relnav export`, `relnav import` and `relnav thin`: sweeps' runs written as a result
//! bundle, read back into a coordinator, or a bundle rewritten smaller.

use std::path::PathBuf;

use clap::Args;
use relnav_server::bundle;
use relnav_server::queue::ImportOutcome;

use super::{ServerUrl, client};

#[derive(Args)]
pub struct ExportArgs {
    /// The sweeps, by id or name; the runs they depend on come along.
    #[arg(required = true)]
    sweeps: Vec<String>,
    /// The bundle's folder: new, empty, or an earlier bundle (replaced).
    #[arg(long)]
    out: PathBuf,
    /// Which artifacts to carry: none, final (succeeded runs' artifacts but their resume
    /// checkpoints), resume (final, and unfinished runs whole: every artifact, every
    /// metric point, so they resume elsewhere) or all (every run's).
    #[arg(long, value_enum, default_value = "final")]
    artifacts: relnav_server::bundle::ArtifactChoice,
    #[command(flatten)]
    thinning: ThinningArgs,
    #[command(flatten)]
    server: ServerUrl,
}

/// What an export or a thinning leaves out.
#[derive(Args)]
struct ThinningArgs {
    /// Carry only artifacts of this name (repeat for several), of those --artifacts
    /// chooses; e.g. `--artifact policy.best.bpk`, the policy a nav.train result scored.
    /// Under `--artifacts resume`, unfinished runs keep all theirs.
    #[arg(long = "artifact", value_name = "NAME", value_parser = artifact_name)]
    artifact_names: Vec<String>,
    /// Keep at most this many points of each metric, evenly spaced, first and last
    /// included (at least 2); results are never thinned. Recorded in the manifest.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(2..))]
    series_max_points: Option<u32>,
}

#[derive(Args)]
pub struct ThinArgs {
    /// The bundle's folder.
    dir: PathBuf,
    /// The thinned bundle's folder (not the bundle's own): new, empty, or an earlier bundle.
    #[arg(long)]
    out: PathBuf,
    /// Which artifacts to keep: none, final, resume or all (default: what the bundle carries).
    #[arg(long, value_enum)]
    artifacts: Option<relnav_server::bundle::ArtifactChoice>,
    #[command(flatten)]
    thinning: ThinningArgs,
}

/// An `--artifact` value: a plain file name, as artifacts are named.
fn artifact_name(name: &str) -> Result<String, String> {
    match relnav_server::run::is_artifact_name(name) {
        true => Ok(name.to_owned()),
        false => Err(format!("{name:?} is not an artifact name (a plain file name)")),
    }
}

impl ThinningArgs {
    fn thinning(&self) -> bundle::Thinning {
        let mut names = self.artifact_names.clone();
        names.sort_unstable();
        names.dedup();
        bundle::Thinning {
            series_max_points: self.series_max_points,
            artifact_names: (!names.is_empty()).then_some(names),
        }
    }
}

#[derive(Args)]
pub struct ImportArgs {
    /// The bundle's folder (`relnav export --out`).
    dir: PathBuf,
    #[command(flatten)]
    server: ServerUrl,
}

pub async fn export(args: ExportArgs) -> anyhow::Result<()> {
    let client = client(args.server)?;
    let sweeps = client.sweep_ids(&args.sweeps).await?;
    let thinning = args.thinning.thinning();
    let exported = bundle::export::export(&client, &sweeps, &args.out, args.artifacts, &thinning).await?;
    print_written(&args.out, &exported);
    Ok(())
}

pub fn thin(args: ThinArgs) -> anyhow::Result<()> {
    let written = bundle::thin::thin(&args.dir, &args.out, args.artifacts, &args.thinning.thinning())?;
    print_written(&args.out, &written);
    Ok(())
}

fn print_written(out: &std::path::Path, exported: &bundle::export::Exported) {
    println!(
        "{}: {} sweeps, {} runs, {} files of {} bytes",
        out.display(),
        exported.sweeps,
        exported.runs,
        exported.files,
        exported.bytes
    );
}

pub async fn import(args: ImportArgs) -> anyhow::Result<()> {
    let limits = relnav_server::bundle::check::Limits::default();
    let body = bundle::files::import_body(&args.dir, &limits)?;
    let report = client(args.server)?.import(&body).await?;
    let new = report.sweeps.iter().filter(|sweep| sweep.new).count();
    println!(
        "{}: {} sweeps ({new} new); {} runs: {} added, {} completed, {} filled, {} kept",
        args.dir.display(),
        report.sweeps.len(),
        report.runs.len(),
        report.count(ImportOutcome::Added),
        report.count(ImportOutcome::Completed),
        report.count(ImportOutcome::Filled),
        report.count(ImportOutcome::Kept),
    );
    Ok(())
}
