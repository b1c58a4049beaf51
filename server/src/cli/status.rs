//! `relnav status`: sweeps with their runs' counts, one sweep's runs, or the registered workers.

use std::fmt::Write as _;

use clap::Args;
use relnav_server::client::ApiClient;
use relnav_server::terminal::printable;

use super::{ServerUrl, client, print_report};

#[derive(Args)]
pub struct StatusArgs {
    /// A sweep's id or name, to list its runs too (status, progress, attempts); without
    /// it, every sweep is listed.
    sweep: Option<String>,
    /// Lists the registered workers instead: where each runs, when last seen, its runs.
    #[arg(long, conflicts_with = "sweep")]
    workers: bool,
    /// Lists the workers of this Slurm job (the id `relnav slurm submit` printed).
    #[arg(long, value_name = "JOB", conflicts_with = "sweep")]
    slurm_job: Option<String>,
    #[command(flatten)]
    server: ServerUrl,
}

pub async fn run(args: StatusArgs) -> anyhow::Result<()> {
    let client = client(args.server)?;
    if args.workers || args.slurm_job.is_some() {
        return print_report(&workers(&client, args.slurm_job.as_deref()).await?);
    }
    let one = match &args.sweep {
        Some(reference) => client.sweep_ids(std::slice::from_ref(reference)).await?.first().copied(),
        None => None,
    };
    let sweeps = match one {
        Some(id) => vec![client.sweep(id).await?],
        None => client.sweeps().await?.as_array().cloned().unwrap_or_default(),
    };
    let mut out = String::new();
    writeln!(out, "{:>5}  {:<28} {:<16} {:>6}  counts", "sweep", "name", "kind", "runs")?;
    for sweep in sweeps {
        let counts = sweep["counts"]
            .as_object()
            .map(|counts| counts.iter().map(|(status, n)| format!("{status}={n}")).collect::<Vec<_>>().join(" "))
            .unwrap_or_default();
        writeln!(
            out,
            "{:>5}  {:<28} {:<16} {:>6}  {counts}",
            // serde_json's Value ignores widths: pad its text.
            sweep["id"].to_string(),
            printable(sweep["name"].as_str().unwrap_or("")),
            printable(sweep["kind"].as_str().unwrap_or("")),
            sweep["total"].to_string()
        )?;
    }
    if let Some(id) = one {
        out.push_str(&sweep_runs(&client, id).await?);
    }
    print_report(&out)
}

/// One line per run of sweep `id`: its status, phase and progress, attempts and last error.
async fn sweep_runs(client: &ApiClient, id: i64) -> anyhow::Result<String> {
    let mut out = String::new();
    writeln!(out, "\n{:>5}  {:<10} {:>18} {:>8} {:>6}  last error", "run", "status", "progress", "attempts", "seed")?;
    for run in client.sweep_runs(id).await? {
        let progress = run["progress"].as_f64().map_or(String::new(), |p| format!("{:.1} %", 100.0 * p));
        // The phase is a short lowercase name (the coordinator refuses others).
        let progress = match run["phase"].as_str() {
            Some(phase) => format!("{phase} {progress}"),
            None => progress,
        };
        let attempts = format!("{}/{}", run["attempts"], run["max_attempts"]);
        writeln!(
            out,
            "{:>5}  {:<10} {:>18} {:>8} {:>6}  {}",
            run["id"].to_string(),
            run["status"].as_str().unwrap_or(""),
            progress,
            attempts,
            run["seed"].to_string(),
            printable(run["last_error"].as_str().unwrap_or(""))
        )?;
    }
    Ok(out)
}

/// The registered workers (of one Slurm job when given), a line each.
async fn workers(client: &ApiClient, slurm_job: Option<&str>) -> anyhow::Result<String> {
    let workers = client.workers(slurm_job).await?;
    let workers = workers.as_array().cloned().unwrap_or_default();
    if let (Some(job), true) = (slurm_job, workers.is_empty()) {
        anyhow::bail!("no worker of Slurm job {job} has registered (yet)");
    }
    let now = relnav_server::time::now_ms();
    let mut out = String::new();
    writeln!(out, "{:<12} {:<32} {:>5} {:>10}  leased runs", "worker", "name", "cores", "last seen")?;
    for worker in workers {
        let seen =
            worker["last_seen_at"].as_i64().map_or(String::new(), |at| format!("{:.0} s ago", (now - at) as f64 / 1e3));
        let runs = worker["leased_runs"]
            .as_array()
            .map(|runs| runs.iter().map(ToString::to_string).collect::<Vec<_>>().join(" "))
            .unwrap_or_default();
        writeln!(
            out,
            "{:<12} {:<32} {:>5} {:>10}  {runs}",
            printable(worker["id"].as_str().unwrap_or("")),
            printable(worker["name"].as_str().unwrap_or("")),
            worker["cores"],
            seen
        )?;
    }
    Ok(out)
}
