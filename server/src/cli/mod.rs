//! The `relnav` binary's commands, a file each: this module holds the command line's
//! shape, the options several commands share and the dispatch.

mod alias;
mod bench;
mod bundle;
mod fixture;
mod local;
mod plot;
mod predict;
mod progress_bar;
mod quickstart;
mod server;
mod slurm;
mod status;
mod submit;
mod table;
mod worker;

use std::time::Duration;

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use relnav_server::auth::Auth;
use relnav_server::client::ApiClient;
use relnav_worker::job::Registry;

/// The command line.
#[derive(Parser)]
#[command(name = "relnav", version = relnav_server::CODE_VERSION, about = "relnav: relational reasoning for social robot navigation, as an experiment server")]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Subcommand)]
pub enum Command {
    /// Runs the coordinator: REST API, gRPC for workers, SQLite queue.
    Server(server::ServerArgs),
    /// Runs a worker that claims runs from a coordinator.
    Worker(worker::WorkerArgs),
    /// Submits the sweeps of a YAML file (one per document).
    Submit(submit::SubmitArgs),
    /// Shows sweeps, or one sweep's runs by status.
    Status(status::StatusArgs),
    /// Prints a sweep's result table.
    Table(table::TableArgs),
    /// Writes sweeps' runs (configs, results, metric series, artifacts) as a result bundle.
    Export(bundle::ExportArgs),
    /// Imports a result bundle: its runs matched as a submission deduplicates, so a
    /// bundle's finished runs complete queued ones and its checkpoints resume here.
    Import(bundle::ImportArgs),
    /// Rewrites a result bundle with fewer artifacts or coarser metric series, as an
    /// export with those options would have written it (results are never thinned).
    Thin(bundle::ThinArgs),
    /// Names trained predictors for the prediction endpoint: set, list, rm.
    Alias(alias::AliasArgs),
    /// Runs experiments/quickstart.yaml end to end on a local coordinator and worker.
    Quickstart(quickstart::QuickstartArgs),
    /// Calls the prediction endpoint with histories from a JSON file (the reference client).
    Predict(predict::PredictArgs),
    /// Draws the figures of stored predict.train runs (curves, heat maps, scenes) as PNG and SVG.
    Plot(plot::PlotArgs),
    /// Runs one job of a kind in this process, without a coordinator.
    Run(local::RunArgs),
    /// Draws one navigation episode: a PNG of the paths and an animated GIF.
    Render(local::RenderArgs),
    /// Runs a benchmark; the last line printed is a JSON object of figures.
    Bench(bench::BenchArgs),
    /// Workers on a Slurm cluster: `submit` a job array that drains a sweep.
    Slurm(slurm::SlurmArgs),
}

/// Writes a command's report to stdout. A reader that stops early (`relnav status |
/// head`) ends the report, not the command: a closed pipe is not an error here.
pub fn print_report(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_all(text.as_bytes()).and_then(|()| stdout.flush()) {
        Err(err) if err.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        written => written.context("writing to stdout"),
    }
}

#[derive(Args, Clone)]
pub struct TokenArg {
    /// Bearer token for every REST and gRPC call.
    #[arg(long, env = "RELNAV_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
}

#[derive(Args, Clone)]
pub struct ServerUrl {
    /// The coordinator's REST URL.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub server: String,
    #[command(flatten)]
    pub token: TokenArg,
}

pub fn default_log_filter(command: &Command) -> &'static str {
    match command {
        Command::Server(_) | Command::Worker(_) => "info",
        _ => "warn",
    }
}

pub async fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Server(args) => server::run(args).await,
        Command::Worker(args) => worker::run(args).await,
        Command::Submit(args) => submit::run(args).await,
        Command::Status(args) => status::run(args).await,
        Command::Table(args) => table::run(args).await,
        Command::Export(args) => bundle::export(args).await,
        Command::Import(args) => bundle::import(args).await,
        Command::Thin(args) => bundle::thin(args),
        Command::Alias(args) => alias::run(args).await,
        Command::Quickstart(args) => quickstart::run(args).await,
        Command::Predict(args) => predict::run(args).await,
        Command::Plot(args) => plot::run(args).await,
        Command::Run(args) => tokio::task::spawn_blocking(move || local::run(args)).await?,
        Command::Render(args) => tokio::task::spawn_blocking(move || local::render(args)).await?,
        Command::Bench(args) => bench::run(args).await,
        Command::Slurm(args) => slurm::run(args).await,
    }
}

/// The job kinds of this build, with the test-only ones when asked.
fn registry(test_kinds: bool) -> Registry {
    match test_kinds {
        true => Registry::with_test_kinds(),
        false => Registry::standard(),
    }
}

/// `value` seconds as a duration, or an error naming `--field`.
fn seconds(field: &str, value: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(value)
        .map_err(|_| anyhow::anyhow!("--{field}: {value} is not a positive number of seconds"))
}

/// Resolves on SIGTERM or Ctrl-C.
async fn terminated() {
    #[cfg(unix)]
    {
        let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(term) => term,
            Err(_) => return std::future::pending().await,
        };
        tokio::select! {
            _ = term.recv() => {}
            _ = tokio::signal::ctrl_c() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = tokio::signal::ctrl_c().await;
}

/// A REST client of the coordinator `server` names.
fn client(server: ServerUrl) -> anyhow::Result<ApiClient> {
    Ok(ApiClient::new(&server.server, Auth::new(server.token.token).context("--token")?))
}
