//! `relnav export` and `relnav import`: sweeps' runs written as a result bundle, and read back into a coordinator.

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
    /// checkpoints) or all (every run's, so unfinished runs can resume elsewhere).
    #[arg(long, value_enum, default_value = "final")]
    artifacts: relnav_server::bundle::ArtifactChoice,
    #[command(flatten)]
    server: ServerUrl,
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
    let exported = relnav_server::bundle::export::export(&client, &sweeps, &args.out, args.artifacts).await?;
    println!(
        "{}: {} sweeps, {} runs, {} files of {} bytes",
        args.out.display(),
        exported.sweeps,
        exported.runs,
        exported.files,
        exported.bytes
    );
    Ok(())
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
