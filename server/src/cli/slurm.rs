//! `relnav slurm submit`: workers on a cluster, as one Slurm job array that drains a
//! sweep. Slurm schedules the nodes; each array task is one `relnav worker`.
//!
//! The script holds no secret: the token reaches the tasks in the environment `sbatch`
//! is called with (`RELNAV_TOKEN`, exported to the job), never on a command line.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context as _;
use clap::{Args, Subcommand};
use relnav_server::auth::Auth;
use relnav_server::client::{ApiClient, sweep_documents};
use relnav_worker::runtime::check_serving;

use super::ServerUrl;

/// `relnav slurm ...`.
#[derive(Args)]
pub struct SlurmArgs {
    #[command(subcommand)]
    action: SlurmAction,
}

#[derive(Subcommand)]
enum SlurmAction {
    /// Submits a job array of workers that drain a sweep, and prints the Slurm job id.
    Submit(SubmitArgs),
}

#[derive(Args)]
struct SubmitArgs {
    /// The sweep: its id on the coordinator, or a YAML file of sweeps to submit first.
    #[arg(long)]
    sweep: String,
    /// Array tasks, one worker each.
    #[arg(long)]
    workers: u32,
    /// CPUs of each task (the worker's compute threads).
    #[arg(long)]
    cpus_per_worker: u32,
    /// Each task's time limit, HH:MM:SS.
    #[arg(long, value_parser = SlurmTime::parse)]
    time: SlurmTime,
    /// The Slurm partition [default: the cluster's].
    #[arg(long)]
    partition: Option<String>,
    /// Prints the script; submits nothing (neither the sweep file nor the job).
    #[arg(long)]
    dry_run: bool,
    /// The coordinator's gRPC URL as the compute nodes reach it.
    #[arg(long, default_value = "http://127.0.0.1:50051")]
    coordinator: String,
    #[command(flatten)]
    server: ServerUrl,
    /// A task exits once no run was offered for this many seconds.
    #[arg(long, default_value_t = 120)]
    exit_when_idle: u64,
    /// Seconds a stopping task lets its run finish before giving it back.
    #[arg(long, default_value_t = 30)]
    grace_secs: u64,
    /// Root of the real datasets, as the compute nodes see it.
    #[arg(long, env = "RELNAV_DATA")]
    data: Option<PathBuf>,
    /// The workers' cache (shared by the tasks).
    #[arg(long, default_value = ".relnav/cache")]
    cache: PathBuf,
    /// Where the script and the tasks' logs are written.
    #[arg(long, default_value = ".relnav/slurm")]
    dir: PathBuf,
    /// The relnav binary the tasks run [default: this one].
    #[arg(long)]
    relnav: Option<PathBuf>,
}

/// A Slurm time limit, `HH:MM:SS`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlurmTime {
    seconds: u64,
}

impl SlurmTime {
    fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("`{text}` is not HH:MM:SS (hours, minutes below 60, seconds below 60)");
        let parts: Vec<&str> = text.split(':').collect();
        let [hours, minutes, seconds] = parts.as_slice() else { return Err(bad()) };
        let number = |part: &str, below: u64| {
            let digits = !part.is_empty() && part.len() <= 6 && part.bytes().all(|b| b.is_ascii_digit());
            digits.then(|| part.parse::<u64>().ok()).flatten().filter(|&n| n < below)
        };
        let (Some(h), Some(m), Some(s)) = (number(hours, 1_000_000), number(minutes, 60), number(seconds, 60)) else {
            return Err(bad());
        };
        let seconds = h * 3600 + m * 60 + s;
        if seconds == 0 {
            return Err(format!("`{text}`: the time limit must be above zero"));
        }
        Ok(Self { seconds })
    }
}

impl std::fmt::Display for SlurmTime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (h, m, s) = (self.seconds / 3600, self.seconds / 60 % 60, self.seconds % 60);
        write!(f, "{h:02}:{m:02}:{s:02}")
    }
}

/// Everything the sbatch script says.
#[derive(Debug, Clone)]
struct JobSpec {
    sweeps: Vec<String>,
    workers: u32,
    cpus_per_worker: u32,
    time: SlurmTime,
    partition: Option<String>,
    coordinator: String,
    exit_when_idle: u64,
    grace_secs: u64,
    relnav: PathBuf,
    cache: PathBuf,
    data: Option<PathBuf>,
    /// Where the script and the tasks' logs go.
    dir: PathBuf,
}

impl JobSpec {
    fn logs(&self) -> PathBuf {
        self.dir.join("logs")
    }

    fn script_path(&self) -> PathBuf {
        self.dir.join(format!("relnav-sweep-{}.sbatch", self.sweeps.join("-")))
    }

    /// The sbatch script: a job array, one `relnav worker` per task.
    fn script(&self) -> String {
        let sweeps = self.sweeps.join(",");
        // SIGTERM this long before the limit: the grace, plus time to give the run back.
        let lead = (self.grace_secs + 30).min(self.time.seconds / 2).max(1);
        let mut out = String::from("#!/bin/bash\n");
        let _ = writeln!(
            out,
            "# relnav workers for sweep {sweeps}, written by `relnav slurm submit` (relnav {}).",
            relnav_server::CODE_VERSION
        );
        out.push_str(
            "# Each array task is one worker: it runs the sweep's runs (and the runs they depend\n\
             # on) and exits once none was offered for --exit-when-idle seconds. SIGTERM (scancel,\n\
             # or the signal before the time limit) gives the current run back to the queue.\n\
             # The token, if any, comes from the environment sbatch ran in (RELNAV_TOKEN).\n",
        );
        let _ = writeln!(out, "#SBATCH --job-name=relnav-sweep-{}", sweeps.replace(',', "-"));
        let _ = writeln!(out, "#SBATCH --array=0-{}", self.workers - 1);
        out.push_str("#SBATCH --ntasks=1\n");
        let _ = writeln!(out, "#SBATCH --cpus-per-task={}", self.cpus_per_worker);
        let _ = writeln!(out, "#SBATCH --time={}", self.time);
        if let Some(partition) = &self.partition {
            let _ = writeln!(out, "#SBATCH --partition={partition}");
        }
        let _ = writeln!(out, "#SBATCH --output={}/relnav-%A_%a.out", self.logs().display());
        let _ = writeln!(out, "#SBATCH --signal=B:TERM@{lead}");
        out.push_str("#SBATCH --export=ALL\n");
        let mut command = vec![
            quote(&self.relnav.display().to_string()),
            "worker".into(),
            "--coordinator".into(),
            quote(&self.coordinator),
        ];
        for sweep in &self.sweeps {
            command.extend(["--sweep".into(), sweep.clone()]);
        }
        command.extend(["--exit-when-idle".into(), self.exit_when_idle.to_string()]);
        command.extend(["--grace-secs".into(), self.grace_secs.to_string()]);
        command.extend(["--cache".into(), quote(&self.cache.display().to_string())]);
        if let Some(data) = &self.data {
            command.extend(["--data".into(), quote(&data.display().to_string())]);
        }
        // exec: the worker is the batch step's process, so Slurm's signals reach it.
        let _ = writeln!(out, "exec {}", command.join(" "));
        out
    }
}

/// `text` as one single-quoted shell word.
fn quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

/// Runs `relnav slurm ...`.
pub async fn run(args: SlurmArgs) -> anyhow::Result<()> {
    match args.action {
        SlurmAction::Submit(args) => submit(args).await,
    }
}

async fn submit(args: SubmitArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.workers >= 1, "--workers must be at least 1");
    anyhow::ensure!(args.cpus_per_worker >= 1, "--cpus-per-worker must be at least 1");
    anyhow::ensure!(args.exit_when_idle >= 1, "--exit-when-idle must be at least 1 s");
    if let Some(partition) = &args.partition {
        let plain =
            !partition.is_empty() && partition.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.,".contains(&b));
        anyhow::ensure!(plain, "--partition: `{partition}` is not a partition name");
    }
    let sbatch = match args.dry_run {
        true => None,
        false => Some(on_path("sbatch").context("sbatch is not on the PATH: run this on a Slurm login node")?),
    };
    let token = args.server.token.token.clone();
    let auth = Auth::new(token.clone()).context("--token")?;
    let client = ApiClient::new(&args.server.server, auth.clone());
    client
        .get_json("/v1/kinds")
        .await
        .with_context(|| format!("the coordinator's REST API at {} does not answer", args.server.server))?;
    check_serving(&args.coordinator, &auth.client().context("--token")?).await.context("--coordinator")?;
    let sweeps = sweep_ids(&client, &args.sweep, args.dry_run).await?;
    let spec = job_spec(&args, sweeps)?;
    let script = spec.script();
    let Some(sbatch) = sbatch else {
        print!("{script}");
        return Ok(());
    };
    let logs = spec.logs();
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let path = spec.script_path();
    std::fs::write(&path, &script).with_context(|| format!("writing {}", path.display()))?;
    let job = sbatch_submit(&sbatch, &path, token.as_deref())?;
    eprintln!(
        "Slurm job {job}: {} workers for sweep {} (script {}, logs {}/relnav-{job}_*.out); `relnav status --slurm-job {job}` lists them",
        spec.workers,
        spec.sweeps.join(", "),
        path.display(),
        logs.display()
    );
    println!("{job}");
    Ok(())
}

/// The sweeps to drain: an id that must exist, or a file's sweeps, submitted (or, in a
/// dry run, named by placeholders).
async fn sweep_ids(client: &ApiClient, sweep: &str, dry_run: bool) -> anyhow::Result<Vec<String>> {
    if let Ok(id) = sweep.parse::<i64>() {
        client.sweep(id).await.with_context(|| format!("--sweep {id}"))?;
        return Ok(vec![id.to_string()]);
    }
    let path = Path::new(sweep);
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--sweep: `{sweep}` is neither a sweep id nor a readable file"))?;
    if dry_run {
        let documents = sweep_documents(&text).with_context(|| format!("--sweep {sweep}"))?;
        return Ok((1..=documents.len()).map(|n| format!("SWEEP_ID_{n}")).collect());
    }
    let replies = client.submit_yaml(&text).await.with_context(|| format!("--sweep {sweep}"))?;
    replies
        .iter()
        .map(|reply| reply["sweep_id"].as_i64().map(|id| id.to_string()).context("the reply names the sweep"))
        .collect()
}

fn job_spec(args: &SubmitArgs, sweeps: Vec<String>) -> anyhow::Result<JobSpec> {
    let relnav = match &args.relnav {
        Some(path) => absolute(path)?,
        None => std::env::current_exe().context("locating this relnav binary")?,
    };
    Ok(JobSpec {
        sweeps,
        workers: args.workers,
        cpus_per_worker: args.cpus_per_worker,
        time: args.time,
        partition: args.partition.clone(),
        coordinator: args.coordinator.clone(),
        exit_when_idle: args.exit_when_idle,
        grace_secs: args.grace_secs,
        relnav,
        cache: absolute(&args.cache)?,
        data: args.data.as_deref().map(absolute).transpose()?,
        dir: absolute(&args.dir)?,
    })
}

fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("resolving {}", path.display()))
}

/// The first `program` on the PATH.
fn on_path(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|dir| dir.join(program)).find(|candidate| candidate.is_file())
}

/// Runs `sbatch --parsable SCRIPT` with the token in its environment; returns the job id.
fn sbatch_submit(sbatch: &Path, script: &Path, token: Option<&str>) -> anyhow::Result<String> {
    let mut command = Command::new(sbatch);
    command.arg("--parsable").arg(script);
    match token {
        Some(token) => command.env("RELNAV_TOKEN", token),
        None => command.env_remove("RELNAV_TOKEN"),
    };
    let output = command.output().with_context(|| format!("running {}", sbatch.display()))?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        anyhow::bail!("sbatch refused the job ({}): {}", output.status, stderr.trim());
    }
    // --parsable prints `JOBID` or `JOBID;CLUSTER`.
    let job = stdout.trim().split(';').next().unwrap_or_default();
    anyhow::ensure!(
        !job.is_empty() && job.bytes().all(|b| b.is_ascii_digit()),
        "sbatch printed no job id: `{}`",
        stdout.trim()
    );
    Ok(job.to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> JobSpec {
        JobSpec {
            sweeps: vec!["7".into()],
            workers: 4,
            cpus_per_worker: 2,
            time: SlurmTime::parse("01:30:00").unwrap(),
            partition: Some("cpu".into()),
            coordinator: "http://login1:50051".into(),
            exit_when_idle: 120,
            grace_secs: 30,
            relnav: "/opt/relnav dir/relnav".into(),
            cache: "/scratch/o'neil/cache".into(),
            data: None,
            dir: "/home/u/.relnav/slurm".into(),
        }
    }

    #[test]
    fn the_script_is_an_array_of_workers_that_drain_the_sweep_and_stop_when_idle() {
        let script = spec().script();
        for line in [
            "#SBATCH --array=0-3",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --time=01:30:00",
            "#SBATCH --partition=cpu",
            "#SBATCH --output=/home/u/.relnav/slurm/logs/relnav-%A_%a.out",
            "#SBATCH --signal=B:TERM@60",
            "#SBATCH --export=ALL",
        ] {
            assert!(script.lines().any(|l| l == line), "missing `{line}` in\n{script}");
        }
        let exec = script.lines().find(|l| l.starts_with("exec ")).expect("an exec line");
        assert_eq!(
            exec,
            "exec '/opt/relnav dir/relnav' worker --coordinator 'http://login1:50051' --sweep 7 \
             --exit-when-idle 120 --grace-secs 30 --cache '/scratch/o'\\''neil/cache'"
        );
        assert!(!script.contains("--token") && !script.contains("--threads"), "threads come from the allocation");
    }

    #[test]
    fn the_signal_comes_before_the_limit_even_for_short_jobs() {
        let mut short = spec();
        short.time = SlurmTime::parse("00:01:00").unwrap();
        assert!(short.script().lines().any(|l| l == "#SBATCH --signal=B:TERM@30"));
    }

    #[test]
    fn time_limits_are_hours_minutes_seconds() {
        assert_eq!(SlurmTime::parse("48:00:05").unwrap().to_string(), "48:00:05");
        assert_eq!(SlurmTime::parse("0:5:0").unwrap().to_string(), "00:05:00");
        for bad in ["1:00", "00:60:00", "00:00:00", "1:2:3:4", "a:00:00", "-1:00:00", ""] {
            assert!(SlurmTime::parse(bad).is_err(), "{bad} accepted");
        }
    }
}
