//! Workers on a real Slurm: a single-node cluster started by
//! `tests/slurm/cluster.sh`, a sweep of `nav.eval` runs drained by a 2-task job array
//! from `relnav slurm submit`, and one task scancelled mid-run.
//!
//! Without Slurm installed the test says so and passes, except under `CI=true`,
//! where a Slurm that is missing or cannot start fails it (`.ci/run` installs it).

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use serde_json::{Value, json};
use support::{Server, eventually, relnav};

const TOKEN: &str = "s3cret-t0ken-5f1c0a";
const RUNS: usize = 6;

/// A single-node Slurm cluster under a temporary folder; stopped when dropped.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl Cluster {
    /// Starts the cluster, or returns why it cannot (a failure under CI=true).
    fn start() -> Result<Self, String> {
        let dir = tempfile::tempdir().map_err(|err| format!("a temporary folder: {err}"))?;
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/slurm/cluster.sh");
        let output = Command::new("bash")
            .arg(&script)
            .arg("start")
            .arg(dir.path())
            .arg("2")
            .output()
            .map_err(|err| format!("running {}: {err}", script.display()))?;
        if !output.status.success() {
            return Err(format!("the cluster did not start: {}", String::from_utf8_lossy(&output.stderr).trim()));
        }
        let conf = dir.path().join("slurm.conf");
        Ok(Self { dir, conf })
    }

    /// A Slurm client command against this cluster.
    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf);
        command
    }

    fn run(&self, program: &str, args: &[&str]) -> String {
        let output = self.command(program).args(args).output().unwrap_or_else(|err| panic!("{program}: {err}"));
        assert!(output.status.success(), "{program} {args:?}: {}", String::from_utf8_lossy(&output.stderr));
        String::from_utf8_lossy(&output.stdout).into_owned()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/slurm/cluster.sh");
        let _ = Command::new("bash").arg(script).arg("stop").arg(self.dir.path()).output();
    }
}

/// The cluster, or None after printing why the test is skipped (a panic under CI=true).
fn cluster_or_skip() -> Option<Cluster> {
    let missing = ["sbatch", "slurmctld", "slurmd", "munged"].into_iter().find(|program| !on_path(program));
    let reason = match missing {
        Some(program) => format!("{program} is not installed (Debian: apt-get install slurm-wlm munge)"),
        None => match Cluster::start() {
            Ok(cluster) => return Some(cluster),
            Err(reason) => reason,
        },
    };
    if std::env::var("CI").is_ok_and(|ci| ci == "true") {
        panic!("CI=true and Slurm cannot run here: {reason}");
    }
    eprintln!("skipping the Slurm test: {reason}");
    None
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|path| std::env::split_paths(&path).any(|dir| dir.join(program).is_file()))
}

async fn get(rest: &str, path: &str) -> Value {
    let reply = reqwest::Client::new().get(format!("{rest}{path}")).bearer_auth(TOKEN).send().await.expect("GET");
    assert!(reply.status().is_success(), "GET {path}: {}", reply.status());
    reply.json().await.expect("a JSON reply")
}

fn text(output: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr))
}

/// The command lines of every process on this machine, NUL bytes as spaces.
fn process_command_lines() -> Vec<String> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    entries
        .flatten()
        .filter_map(|entry| std::fs::read(entry.path().join("cmdline")).ok())
        .map(|bytes| String::from_utf8_lossy(&bytes).replace('\0', " "))
        .collect()
}

/// `scontrol show job` fields of one array task, e.g. `JobState`.
fn job_field(cluster: &Cluster, task: &str, field: &str) -> String {
    let shown = cluster.run("scontrol", &["show", "job", "--oneliner", task]);
    let prefix = format!("{field}=");
    shown.split_whitespace().find_map(|part| part.strip_prefix(&prefix)).unwrap_or_default().to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_array_drains_a_sweep_exactly_once_and_an_scancelled_task_loses_nothing() {
    let Some(cluster) = cluster_or_skip() else { return };
    let work = tempfile::tempdir().expect("a temporary folder");
    let server = Server::start(
        &work.path().join("relnav.db"),
        None,
        &["--token", TOKEN, "--lease-secs", "6", "--heartbeat-secs", "1"],
    );

    // Six nav.eval runs of a few seconds each: long enough to be caught mid-run.
    let sweep = json!({ "name": "slurm", "kind": "nav.eval", "base": { "episodes": 400 },
        "grid": { "policy": ["orca", "dsoa"] }, "seeds": [0, 1, 2] });
    let reply = reqwest::Client::new()
        .post(format!("{}/v1/sweeps", server.rest))
        .bearer_auth(TOKEN)
        .json(&sweep)
        .send()
        .await
        .expect("POST");
    assert!(reply.status().is_success(), "submit: {}", reply.status());
    let sweep_id = reply.json::<Value>().await.expect("JSON")["sweep_id"].as_i64().expect("a sweep id");

    let slurm_dir = work.path().join("slurm");
    let submit = relnav()
        .current_dir(work.path())
        .args(["slurm", "submit", "--sweep", &sweep_id.to_string(), "--workers", "2", "--cpus-per-worker", "1"])
        .args(["--time", "00:10:00", "--exit-when-idle", "4", "--grace-secs", "0"])
        .args(["--coordinator", &server.grpc, "--server", &server.rest])
        .arg("--dir")
        .arg(&slurm_dir)
        .env("RELNAV_TOKEN", TOKEN)
        .env("RELNAV_LOG", "info")
        .env("SLURM_CONF", &cluster.conf)
        .output()
        .expect("relnav slurm submit runs");
    assert!(submit.status.success(), "relnav slurm submit: {}", text(&submit));
    let job = String::from_utf8_lossy(&submit.stdout).trim().to_owned();
    assert!(!job.is_empty() && job.bytes().all(|b| b.is_ascii_digit()), "a job id, not `{job}`");
    let script =
        std::fs::read_to_string(slurm_dir.join(format!("relnav-sweep-{sweep_id}.sbatch"))).expect("the script");
    assert!(!script.contains(TOKEN), "the token is not written into the script");

    // Both tasks register under their array names; cancel task 1 while it holds a run.
    let cancelled_task = format!("slurm-{job}_1@");
    let (cancelled_worker, cancelled_run) = eventually("task 1 to hold a run", Duration::from_secs(120), || async {
        let workers = get(&server.rest, &format!("/v1/workers?slurm_job={job}")).await;
        workers.as_array()?.iter().find_map(|worker| {
            let run = worker["leased_runs"].as_array()?.first()?.as_i64()?;
            let name = worker["name"].as_str()?;
            name.starts_with(&cancelled_task).then(|| (worker["id"].as_str().map(str::to_owned), run))
        })
    })
    .await;
    // (The test's own server was given --token on its command line; the job's workers must not be.)
    let lines = process_command_lines();
    let workers: Vec<&String> =
        lines.iter().filter(|line| line.contains(" worker ") && line.contains(&server.grpc)).collect();
    assert!(!workers.is_empty(), "the job's workers run on this machine");
    assert!(!workers.iter().any(|line| line.contains(TOKEN)), "no worker shows the token: {workers:?}");
    cluster.run("scancel", &[&format!("{job}_1")]);

    // Every run succeeds, each exactly once; the cancelled task's run was given back.
    eventually("every run to succeed", Duration::from_secs(300), || async {
        let sweep = get(&server.rest, &format!("/v1/sweeps/{sweep_id}")).await;
        (sweep["counts"]["succeeded"] == RUNS).then_some(())
    })
    .await;
    let runs = get(&server.rest, &format!("/v1/runs?sweep={sweep_id}")).await;
    let mut names = std::collections::BTreeSet::new();
    for run in runs["runs"].as_array().expect("runs") {
        let id = run["id"].as_i64().expect("an id");
        let detail = get(&server.rest, &format!("/v1/runs/{id}")).await;
        let attempts = detail["attempts_log"].as_array().expect("attempts");
        let succeeded: Vec<&Value> = attempts.iter().filter(|a| a["outcome"] == "succeeded").collect();
        assert_eq!(succeeded.len(), 1, "run {id} succeeded exactly once: {attempts:?}");
        names.extend(attempts.iter().filter_map(|a| a["worker_name"].as_str().map(str::to_owned)));
        if id == cancelled_run {
            let by_cancelled = attempts.iter().find(|a| a["worker_id"].as_str() == cancelled_worker.as_deref());
            let outcome = by_cancelled.expect("the cancelled task's attempt")["outcome"].as_str().unwrap_or_default();
            assert!(matches!(outcome, "released" | "lost"), "the scancelled task's run was given back, not {outcome}");
            assert_ne!(succeeded[0]["worker_id"].as_str(), cancelled_worker.as_deref(), "another task finished it");
        }
    }
    let first_task = format!("slurm-{job}_0@");
    assert!(names.iter().any(|name| name.starts_with(&first_task)), "attempts show where they ran: {names:?}");
    let status = relnav()
        .args(["status", "--slurm-job", &job, "--server", &server.rest])
        .env("RELNAV_TOKEN", TOKEN)
        .output()
        .expect("relnav status runs");
    let listed = String::from_utf8_lossy(&status.stdout);
    assert!(
        listed.contains(&first_task) && listed.contains(&cancelled_task),
        "relnav status lists the job's workers:\n{listed}"
    );

    // With the queue empty the remaining task exits by itself, with status 0.
    eventually("the job array to end", Duration::from_secs(60), || async {
        cluster.run("squeue", &["--noheader", "--jobs", &job]).trim().is_empty().then_some(())
    })
    .await;
    let first = format!("{job}_0");
    assert_eq!(job_field(&cluster, &first, "JobState"), "COMPLETED", "task 0 ended by itself");
    assert_eq!(job_field(&cluster, &first, "ExitCode"), "0:0");
    assert_eq!(job_field(&cluster, &format!("{job}_1"), "JobState"), "CANCELLED");
    let log = std::fs::read_to_string(slurm_dir.join(format!("logs/relnav-{job}_0.out"))).expect("task 0's log");
    assert!(log.contains("worker stopped") && log.contains("idle"), "task 0 stopped because idle:\n{log}");
    drop(server);
}

/// A fake `sbatch` in a folder of its own that records every call; for the refusals.
fn fake_sbatch(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).expect("a bin folder");
    let script = bin.join("sbatch");
    let log = dir.join("sbatch-calls");
    std::fs::write(&script, format!("#!/bin/sh\necho \"$@\" >> '{}'\necho 77\n", log.display())).expect("writes");
    let executable = std::os::unix::fs::PermissionsExt::from_mode(0o755);
    std::fs::set_permissions(&script, executable).expect("chmod 755");
    bin
}

fn slurm_submit(dir: &Path, path: &Path, args: &[String]) -> Output {
    relnav()
        .current_dir(dir)
        .args(["slurm", "submit", "--workers", "2", "--cpus-per-worker", "1"])
        .args(args)
        .env("PATH", path)
        .env_remove("RELNAV_TOKEN")
        .output()
        .expect("relnav slurm submit runs")
}

fn words(text: &str) -> Vec<String> {
    text.split_whitespace().map(str::to_owned).collect()
}

#[tokio::test]
async fn slurm_submit_refuses_what_it_cannot_submit_in_one_line_and_submits_nothing() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let bin = fake_sbatch(dir.path());
    let sweep = json!({ "name": "s", "kind": "nav.eval", "base": { "episodes": 2 } });
    let reply = reqwest::Client::new().post(format!("{}/v1/sweeps", server.rest)).json(&sweep).send().await.unwrap();
    let sweep_id = reply.json::<Value>().await.unwrap()["sweep_id"].as_i64().unwrap();
    let (rest, grpc, dead) = (&server.rest, &server.grpc, "http://127.0.0.1:9");
    let good = format!("--sweep {sweep_id} --time 00:05:00 --server {rest} --coordinator {grpc}");

    let cases: Vec<(String, &Path, &str)> = vec![
        (good.clone(), dir.path(), "sbatch is not on the PATH"),
        (format!("--sweep 999 --time 00:05:00 --server {rest} --coordinator {grpc}"), &bin, "--sweep 999"),
        (format!("--sweep nope.yaml --time 00:05:00 --server {rest} --coordinator {grpc}"), &bin, "neither a sweep id"),
        (format!("--sweep {sweep_id} --time 00:05:00 --server {dead} --coordinator {grpc}"), &bin, "does not answer"),
        (format!("--sweep {sweep_id} --time 00:05:00 --server {rest} --coordinator {dead}"), &bin, "--coordinator"),
        (format!("--sweep {sweep_id} --time 1:00 --server {rest} --coordinator {grpc}"), &bin, "HH:MM:SS"),
    ];
    for (args, path, needle) in cases {
        let output = slurm_submit(dir.path(), path, &words(&args));
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args} was accepted");
        assert!(stderr.contains(needle), "{args}: `{needle}` not in {stderr}");
        assert!(!dir.path().join("sbatch-calls").exists(), "{args}: sbatch was called");
    }
    let sweeps = support::get_json(&format!("{rest}/v1/sweeps")).await;
    assert_eq!(sweeps.as_array().map(Vec::len), Some(1), "no sweep was submitted");

    // A dry run prints the script and calls nothing.
    let dry = slurm_submit(dir.path(), &bin, &words(&format!("{good} --dry-run")));
    assert!(dry.status.success(), "{}", text(&dry));
    let script = String::from_utf8_lossy(&dry.stdout);
    assert!(script.starts_with("#!/bin/bash") && script.contains("#SBATCH --array=0-1"), "{script}");
    assert!(script.contains(&format!("--sweep {sweep_id} ")), "{script}");
    assert!(!dir.path().join("sbatch-calls").exists(), "a dry run calls no sbatch");

    // A real submission calls sbatch once and prints the job id it got.
    let real = slurm_submit(dir.path(), &bin, &words(&good));
    assert!(real.status.success(), "{}", text(&real));
    assert_eq!(String::from_utf8_lossy(&real.stdout).trim(), "77");
    let calls = std::fs::read_to_string(dir.path().join("sbatch-calls")).expect("sbatch was called");
    assert_eq!(calls.lines().count(), 1);
    assert!(calls.starts_with("--parsable ") && calls.trim().ends_with(&format!("relnav-sweep-{sweep_id}.sbatch")));
}
