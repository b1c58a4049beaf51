//! End to end with real processes on loopback and a file-backed SQLite: two
//! `relnav worker`s run a sweep submitted by `relnav submit`; a worker killed
//! with -9 loses its lease; a coordinator killed with -9 restarts on the same
//! file; SIGTERM gives a lease back; panics are reported; auth covers gRPC.

mod support;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use relnav_proto::v1::{ClaimRequest, CompleteRequest, HeartbeatRequest, RegisterRequest, RunToken};
use relnav_worker::runtime::{ClientAuth, connect};
use serde_json::{Value, json};
use support::{Server, Worker, eventually, get_json, relnav, submit, sweep_counts, wait_for_count};

const FAST: &[&str] = &["--lease-secs", "2", "--heartbeat-secs", "0.3", "--backoff-base-ms", "50"];

async fn run(server: &Server, run_id: i64) -> Value {
    get_json(&format!("{}/v1/runs/{run_id}", server.rest)).await
}

#[tokio::test(flavor = "multi_thread")]
async fn a_sweep_runs_on_two_workers_and_tabulates_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let _workers = [Worker::start(&server.grpc, &[]), Worker::start(&server.grpc, &[])];
    let file = dir.path().join("sweep.yaml");
    std::fs::write(
        &file,
        "name: two-workers\nkind: test.sleep\nbase: { sleep_ms: 300, steps: 3, noise: 0.5 }\n\
         grid: { value: [1, 10] }\nseeds: [0, 1, 2, 3]\n---\nname: second\nkind: test.sleep\n",
    )
    .unwrap();
    let out = relnav().args(["submit", "--server", &server.rest]).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<Value> =
        String::from_utf8(out.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2, "one reply per document");
    let sweep_id = lines[0]["sweep_id"].as_i64().unwrap();
    wait_for_count(&server, sweep_id, "succeeded", 8, Duration::from_secs(60)).await;

    let mut workers = BTreeSet::new();
    for run_id in lines[0]["run_ids"].as_array().unwrap() {
        let detail = run(&server, run_id.as_i64().unwrap()).await;
        assert_eq!(detail["attempts_log"].as_array().unwrap().len(), 1);
        workers.insert(detail["attempts_log"][0]["worker_id"].as_str().unwrap().to_owned());
        let metrics = get_json(&format!("{}/v1/runs/{run_id}/metrics?name=loss", server.rest)).await;
        assert_eq!(metrics["points"].as_array().unwrap().len(), 3, "every step's metric arrives");
    }
    assert_eq!(workers.len(), 2, "both workers took runs: {workers:?}");

    let table = |format: &str| {
        let out = relnav()
            .args(["table", &sweep_id.to_string(), "--rows", "value", "--metric", "value,steps", "--format", format])
            .args(["--server", &server.rest])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let md = table("md");
    assert!(md.starts_with("| value | value | steps |\n|---|---|---|\n| 1.0 | "), "{md}");
    assert!(md.contains("| 10.0 | ") && md.contains("| 3.000 ± 0.000 (n=4) |"), "{md}");
    assert_eq!(table("csv").lines().count(), 5);
    assert!(table("tex").contains("\\midrule"));
    let json_table: Value = serde_json::from_str(&table("json")).unwrap();
    assert_eq!(json_table["cells"].as_array().unwrap().len(), 4);
    let status = relnav().args(["status", "--server", &server.rest]).output().unwrap();
    assert!(String::from_utf8(status.stdout).unwrap().contains("succeeded=8"));
    // By name, with one line per run; the table takes the name too.
    let status = relnav().args(["status", "two-workers", "--server", &server.rest]).output().unwrap();
    let text = String::from_utf8(status.stdout).unwrap();
    let run_lines: Vec<&str> = text.lines().filter(|line| line.contains("succeeded ")).collect();
    assert_eq!(run_lines.len(), 8, "{text}");
    assert!(run_lines.iter().all(|line| line.contains("100.0 %") && line.contains("1/")), "{text}");
    let by_name = relnav()
        .args(["table", "two-workers", "--rows", "value", "--metric", "value,steps", "--server", &server.rest])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8(by_name.stdout).unwrap(), md);
    // A reader that stops early (`relnav status | head`) ends the report, not the command.
    let mut piped = relnav()
        .args(["status", "two-workers", "--server", &server.rest])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(piped.stdout.take());
    let closed = piped.wait_with_output().unwrap();
    assert!(closed.status.success(), "{}", String::from_utf8_lossy(&closed.stderr));
    let unknown = relnav().args(["status", "three-workers", "--server", &server.rest]).output().unwrap();
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("no sweep is named `three-workers`"));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_killed_with_a_lease_loses_it_and_the_run_finishes_once() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let mut doomed = Worker::start(&server.grpc, &[]);
    let submitted = submit(&server, json!({ "name": "k", "kind": "test.sleep", "base": { "sleep_ms": 1500 } })).await;
    let (sweep_id, run_id) = (submitted["sweep_id"].as_i64().unwrap(), submitted["run_ids"][0].as_i64().unwrap());
    wait_for_count(&server, sweep_id, "leased", 1, Duration::from_secs(20)).await;
    doomed.kill();
    let _survivor = Worker::start(&server.grpc, &[]);
    wait_for_count(&server, sweep_id, "succeeded", 1, Duration::from_secs(30)).await;
    let detail = run(&server, run_id).await;
    let outcomes: Vec<&str> =
        detail["attempts_log"].as_array().unwrap().iter().map(|a| a["outcome"].as_str().unwrap()).collect();
    assert_eq!(outcomes, ["lost", "succeeded"], "{detail}");
    assert_ne!(detail["attempts_log"][0]["worker_id"], detail["attempts_log"][1]["worker_id"]);
}

#[tokio::test(flavor = "multi_thread")]
async fn a_stale_lease_token_is_refused_over_grpc() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &["--lease-secs", "1", "--heartbeat-secs", "0.3"]);
    let submitted = submit(&server, json!({ "name": "s", "kind": "test.sleep" })).await;
    let run_id = submitted["run_ids"][0].as_i64().unwrap();
    let mut client = connect(&server.grpc, &ClientAuth::anonymous(), 1 << 20).unwrap();
    let register = RegisterRequest {
        host: "t".into(),
        cores: 1,
        code_version: "t".into(),
        kinds: vec!["test.sleep".into()],
        ..RegisterRequest::default()
    };
    let worker_id = client.register(register).await.unwrap().into_inner().worker_id;
    let lease = client
        .claim(ClaimRequest { worker_id, cpus: 1, wait_ms: 1000, sweep_ids: Vec::new() })
        .await
        .unwrap()
        .into_inner()
        .lease
        .unwrap();
    let stale = RunToken { run_id, lease_token: lease.lease_token };
    // Play dead past the lease; a real worker then takes and finishes the run.
    tokio::time::sleep(Duration::from_millis(1600)).await;
    let _worker = Worker::start(&server.grpc, &[]);
    wait_for_count(&server, submitted["sweep_id"].as_i64().unwrap(), "succeeded", 1, Duration::from_secs(20)).await;
    let heartbeat = client
        .heartbeat(HeartbeatRequest { run: Some(stale.clone()), progress: 0.5, phase: String::new() })
        .await
        .unwrap_err();
    assert_eq!(heartbeat.code(), tonic::Code::FailedPrecondition, "{heartbeat}");
    // What a worker sends is bounded before anything is read into the database.
    let long = RegisterRequest { host: "h".repeat(100_000), cores: 1, ..RegisterRequest::default() };
    assert_eq!(client.register(long).await.unwrap_err().code(), tonic::Code::InvalidArgument);
    let metrics: serde_json::Map<String, Value> = (0..20_000).map(|i| (format!("m{i}"), json!(1.0))).collect();
    let result_json = json!({ "metrics": metrics }).to_string();
    let many = client.complete(CompleteRequest { run: Some(stale.clone()), result_json }).await.unwrap_err();
    assert_eq!(many.code(), tonic::Code::InvalidArgument, "{many}");
    let result_json = json!({ "metrics": { "value": -1.0 } }).to_string();
    let complete = client.complete(CompleteRequest { run: Some(stale), result_json }).await.unwrap_err();
    assert_eq!(complete.code(), tonic::Code::FailedPrecondition);
    assert_eq!(run(&server, run_id).await["result"]["metrics"]["value"], json!(1.0), "the stale result is not stored");
}

/// An upload from a caller without the lease is refused on its first chunk: the server
/// stops reading, so at most HTTP/2's flow-control window of the stream is ever sent,
/// never the 200 MiB the caller offers.
#[tokio::test(flavor = "multi_thread")]
async fn an_artifact_upload_without_the_lease_is_refused_before_its_bytes_are_read() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};

    use futures::StreamExt as _;
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let submitted = submit(&server, json!({ "name": "s", "kind": "test.sleep" })).await;
    let run_id = submitted["run_ids"][0].as_i64().unwrap();
    let mut client = connect(&server.grpc, &ClientAuth::anonymous(), 4 << 20).unwrap();
    let pulled = Arc::new(AtomicUsize::new(0));
    let counter = pulled.clone();
    let chunks = futures::stream::iter(0..200).map(move |index| {
        counter.fetch_add(1, Ordering::SeqCst);
        relnav_proto::v1::ArtifactChunk {
            run: (index == 0).then(|| RunToken { run_id, lease_token: "never-leased".into() }),
            name: if index == 0 { "blob.bin".into() } else { String::new() },
            sha256: String::new(),
            data: vec![7u8; 1 << 20],
        }
    });
    let refused = client.put_artifact(chunks).await.expect_err("no lease, no upload");
    assert_eq!(refused.code(), tonic::Code::FailedPrecondition, "{refused}");
    let sent = pulled.load(Ordering::SeqCst);
    assert!(sent < 50, "the server read {sent} of 200 MiB-chunks before refusing");
    assert!(run(&server, run_id).await["artifacts"].as_array().unwrap().is_empty());
}

#[tokio::test(flavor = "multi_thread")]
async fn a_coordinator_killed_mid_sweep_restarts_on_its_file_and_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("relnav.db");
    let mut server = Server::start(&db, None, &["--lease-secs", "5", "--heartbeat-secs", "0.3"]);
    let ports = server.ports();
    let _workers = [Worker::start(&server.grpc, &[]), Worker::start(&server.grpc, &[])];
    let body = json!({ "name": "restart", "kind": "test.sleep", "base": { "sleep_ms": 400 }, "grid": { "value": (0..12).collect::<Vec<_>>() } });
    let submitted = submit(&server, body).await;
    let sweep_id = submitted["sweep_id"].as_i64().unwrap();
    eventually("some progress", Duration::from_secs(30), || async {
        (3 <= sweep_counts(&server, sweep_id).await["succeeded"].as_u64().unwrap_or(0)).then_some(())
    })
    .await;
    server.kill();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let server = Server::start(&db, Some(ports), &["--lease-secs", "5", "--heartbeat-secs", "0.3"]);
    wait_for_count(&server, sweep_id, "succeeded", 12, Duration::from_secs(60)).await;
    assert_eq!(sweep_counts(&server, sweep_id).await, json!({ "succeeded": 12 }));
    for run_id in submitted["run_ids"].as_array().unwrap() {
        let detail = run(&server, run_id.as_i64().unwrap()).await;
        let succeeded =
            detail["attempts_log"].as_array().unwrap().iter().filter(|a| a["outcome"] == "succeeded").count();
        assert_eq!(succeeded, 1, "run {run_id} completed once: {detail}");
        assert!(detail["result"]["metrics"]["value"].is_number());
    }
}

/// An artifact stored while the coordinator restarts waits for it, as metrics and the
/// completion do: the run succeeds on its first attempt with its artifact.
#[tokio::test(flavor = "multi_thread")]
async fn an_artifact_upload_outlives_a_coordinator_restart_without_losing_an_attempt() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("relnav.db");
    let settings = ["--lease-secs", "30", "--heartbeat-secs", "0.3"];
    let mut server = Server::start(&db, None, &settings);
    let ports = server.ports();
    let _worker = Worker::start(&server.grpc, &[]);
    let base = json!({ "sleep_ms": 1500, "artifact_bytes": 3_000_000 });
    let submitted = submit(&server, json!({ "name": "upload", "kind": "test.sleep", "base": base })).await;
    let (sweep_id, run_id) = (submitted["sweep_id"].as_i64().unwrap(), submitted["run_ids"][0].as_i64().unwrap());
    wait_for_count(&server, sweep_id, "leased", 1, Duration::from_secs(20)).await;
    // Down from before the job stores its artifact (after 1.5 s) until well after.
    server.kill();
    tokio::time::sleep(Duration::from_secs(4)).await;
    let server = Server::start(&db, Some(ports), &settings);
    wait_for_count(&server, sweep_id, "succeeded", 1, Duration::from_secs(60)).await;
    let detail = run(&server, run_id).await;
    assert_eq!(detail["attempts"], 1, "{detail}");
    assert_eq!(detail["attempts_log"].as_array().unwrap().len(), 1, "{detail}");
    assert!(detail["artifacts"].as_array().unwrap().contains(&json!("blob.bin")), "{detail}");
}

#[tokio::test(flavor = "multi_thread")]
async fn sigterm_gives_the_lease_back_and_cancel_reaches_a_running_job() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let mut worker = Worker::start(&server.grpc, &["--grace-secs", "0"]);
    let submitted = submit(&server, json!({ "name": "t", "kind": "test.sleep", "base": { "sleep_ms": 60000 } })).await;
    let (sweep_id, run_id) = (submitted["sweep_id"].as_i64().unwrap(), submitted["run_ids"][0].as_i64().unwrap());
    wait_for_count(&server, sweep_id, "leased", 1, Duration::from_secs(20)).await;
    let killed = Command::new("kill").args(["-TERM", &worker.child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let exit = tokio::task::spawn_blocking(move || worker.child.wait()).await.unwrap().unwrap();
    assert!(exit.success(), "the worker exits cleanly: {exit}");
    let detail = run(&server, run_id).await;
    assert_eq!(detail["status"], "queued", "{detail}");
    assert_eq!(detail["attempts_log"][0]["outcome"], "released");
    assert_eq!(detail["attempts"], 0, "a released lease is not an attempt");

    let _worker = Worker::start(&server.grpc, &[]);
    wait_for_count(&server, sweep_id, "leased", 1, Duration::from_secs(20)).await;
    let cancel = reqwest::Client::new().post(format!("{}/v1/runs/{run_id}/cancel", server.rest)).send().await.unwrap();
    assert_eq!(cancel.status(), 200);
    wait_for_count(&server, sweep_id, "cancelled", 1, Duration::from_secs(10)).await;
    assert_eq!(run(&server, run_id).await["attempts_log"][1]["outcome"], "cancelled");
}

/// A job that never returns (stuck in a read, say) does not keep a stopping worker: at the
/// end of the grace period and the stop wait the worker gives the lease back and exits.
#[tokio::test(flavor = "multi_thread")]
async fn a_job_that_ignores_the_stop_is_abandoned_after_the_grace_period() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let mut worker = Worker::start(&server.grpc, &["--grace-secs", "1"]);
    let base = json!({ "sleep_ms": 600_000, "ignore_cancel": true });
    let submitted = submit(&server, json!({ "name": "stuck", "kind": "test.sleep", "base": base })).await;
    let (sweep_id, run_id) = (submitted["sweep_id"].as_i64().unwrap(), submitted["run_ids"][0].as_i64().unwrap());
    wait_for_count(&server, sweep_id, "leased", 1, Duration::from_secs(20)).await;
    let killed = Command::new("kill").args(["-TERM", &worker.child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let started = std::time::Instant::now();
    let exit = tokio::task::spawn_blocking(move || worker.child.wait()).await.unwrap().unwrap();
    assert!(exit.success(), "the worker exits cleanly: {exit}");
    // The job would sleep ten minutes; the worker waits the grace period and the stop wait.
    assert!(started.elapsed() < Duration::from_secs(60), "the worker waited {:?}", started.elapsed());
    let detail = run(&server, run_id).await;
    assert_eq!(detail["status"], "queued", "{detail}");
    assert_eq!(detail["attempts_log"][0]["outcome"], "released", "{detail}");
}

#[tokio::test(flavor = "multi_thread")]
async fn panics_and_errors_are_reported_retried_and_dead_lettered() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let _worker = Worker::start(&server.grpc, &[]);
    let panicky = submit(&server, json!({ "name": "p", "kind": "test.sleep", "base": { "panic": true } })).await;
    let failing = submit(
        &server,
        json!({ "name": "f", "kind": "test.sleep", "base": { "fail_attempts": 9 }, "max_attempts": 2 }),
    )
    .await;
    let permanent =
        submit(&server, json!({ "name": "x", "kind": "test.sleep", "base": { "fail_permanently": true } })).await;
    wait_for_count(&server, panicky["sweep_id"].as_i64().unwrap(), "succeeded", 1, Duration::from_secs(30)).await;
    wait_for_count(&server, failing["sweep_id"].as_i64().unwrap(), "dead", 1, Duration::from_secs(30)).await;
    wait_for_count(&server, permanent["sweep_id"].as_i64().unwrap(), "failed", 1, Duration::from_secs(30)).await;
    let detail = run(&server, panicky["run_ids"][0].as_i64().unwrap()).await;
    assert_eq!(detail["attempts_log"][0]["outcome"], "failed");
    assert_eq!(detail["attempts_log"][0]["error"], "job panicked: test.sleep was asked to panic");
    let detail = run(&server, failing["run_ids"][0].as_i64().unwrap()).await;
    assert_eq!(detail["attempts_log"].as_array().unwrap().len(), 2);
    assert_eq!(detail["last_error"], "test.sleep fails attempt 2");
    let detail = run(&server, permanent["run_ids"][0].as_i64().unwrap()).await;
    assert_eq!(detail["attempts_log"].as_array().unwrap().len(), 1, "no retry when retrying cannot help");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_token_guards_rest_and_grpc_and_open_binds_need_one() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &["--token", "s3cret"]);
    let unauthorised = reqwest::get(format!("{}/v1/sweeps", server.rest)).await.unwrap();
    assert_eq!(unauthorised.status(), 401);
    let mut anonymous = connect(&server.grpc, &ClientAuth::anonymous(), 1 << 20).unwrap();
    let register =
        RegisterRequest { host: "t".into(), cores: 1, code_version: "t".into(), ..RegisterRequest::default() };
    let err = anonymous.register(register.clone()).await.unwrap_err();
    assert_eq!(err.code(), tonic::Code::Unauthenticated);
    let mut trusted = connect(&server.grpc, &ClientAuth::bearer(Some("s3cret")).unwrap(), 1 << 20).unwrap();
    assert!(trusted.register(register).await.is_ok());
    let mut health = tonic_health::pb::health_client::HealthClient::new(
        tonic::transport::Endpoint::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap(),
    );
    let refused = health.check(tonic_health::pb::HealthCheckRequest { service: String::new() }).await.unwrap_err();
    assert_eq!(refused.code(), tonic::Code::Unauthenticated, "health needs the token too");

    let open = relnav()
        .args(["server", "--db"])
        .arg(dir.path().join("other.db"))
        .args(["--listen", "0.0.0.0:0", "--grpc-listen", "127.0.0.1:0"])
        .env_remove("RELNAV_TOKEN")
        .output()
        .unwrap();
    assert!(!open.status.success());
    assert!(String::from_utf8_lossy(&open.stderr).contains("refusing to listen on 0.0.0.0:0 without a token"));
}

#[tokio::test(flavor = "multi_thread")]
async fn nav_eval_runs_through_the_server_and_tabulates() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let _worker = Worker::start(&server.grpc, &[]);
    let body = json!({ "name": "nav", "kind": "nav.eval", "base": { "episodes": 12 }, "grid": { "policy": ["orca", "dsoa"] } });
    let submitted = submit(&server, body).await;
    let sweep_id = submitted["sweep_id"].as_i64().unwrap();
    wait_for_count(&server, sweep_id, "succeeded", 2, Duration::from_secs(120)).await;
    let url = format!("{}/v1/sweeps/{sweep_id}/table?rows=policy&metric=sr_pct,cr_pct,gi_pct&format=json", server.rest);
    let table = get_json(&url).await;
    let cells = table["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 6);
    for cell in cells {
        let mean = cell["mean"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&mean), "{cell}");
        assert_eq!(cell["n"], 1);
    }
    let detail = run(&server, submitted["run_ids"][0].as_i64().unwrap()).await;
    assert_eq!(detail["result"]["metrics"]["episodes"], 12.0);
}

/// The pipeline of Section V through the server: a nav.train run, then a nav.eval of
/// its stored policy named by run id; the worker fetches the artifact over gRPC and
/// scores what the trainer scored on the same cases.
#[tokio::test(flavor = "multi_thread")]
async fn a_trained_navigator_is_evaluated_from_its_run_artifact() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let _worker = Worker::start(&server.grpc, &[]);
    let train = json!({
        "name": "train",
        "kind": "nav.train",
        "base": {
            "policy": "compact",
            "ppo": { "n_envs": 2, "n_steps": 8, "epochs": 1, "minibatches": 1 },
            "train": { "total_env_steps": 32, "eval_episodes": 4, "select": null },
            "warm_start": null,
        },
        "requires": { "cpus": 1 },
    });
    let train_run = submit(&server, train).await["run_ids"][0].as_i64().unwrap();
    let checkpoint = json!({ "run": train_run, "artifact": "policy.final.bpk" });
    let eval = json!({ "name": "eval", "kind": "nav.eval", "base": { "policy": "rl", "checkpoint": checkpoint, "episodes": 4 } });
    let submitted = submit(&server, eval).await;
    let sweep_id = submitted["sweep_id"].as_i64().unwrap();
    wait_for_count(&server, sweep_id, "succeeded", 1, Duration::from_secs(240)).await;
    let trained = run(&server, train_run).await;
    let scored = run(&server, submitted["run_ids"][0].as_i64().unwrap()).await;
    assert_eq!(scored["depends_on"], json!([train_run]));
    for name in ["sr_pct", "cr_pct", "tr_pct", "mean_return"] {
        assert_eq!(scored["result"]["metrics"][name], trained["result"]["metrics"][name], "{name}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn quickstart_runs_a_sweep_file_and_prints_its_table() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("tiny.yaml");
    std::fs::write(
        &file,
        "name: tiny-nav\nkind: nav.eval\nbase: { episodes: 6 }\ngrid: { policy: [orca, dsoa] }\n\
         table: { rows: [policy], metrics: [sr_pct, cr_pct] }\n",
    )
    .unwrap();
    let quickstart = || {
        relnav()
            .current_dir(dir.path())
            .args(["quickstart", "--threads", "2", "--file"])
            .arg(&file)
            .env("RELNAV_LOG", "warn")
            .output()
            .unwrap()
    };
    let out = quickstart();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("| policy | sr_pct | cr_pct |"), "{stdout}");
    assert!(stdout.contains("| orca | ") && stdout.contains("| dsoa | "), "{stdout}");
    assert!(dir.path().join("relnav.db").is_file(), "the database is a file in the working folder");
    let again = quickstart();
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 new runs, 2 reused"),
        "a second quickstart reuses results"
    );
}

/// `experiments/quickstart.yaml`'s predictor sweep with its budget cut to a few windows:
/// the table it prints compares SCG with the full model over the file's seeds and scores
/// the full model's groups.
#[tokio::test(flavor = "multi_thread")]
async fn the_quickstart_predictor_sweep_runs_at_a_reduced_size() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/quickstart.yaml"))
        .expect("the quickstart file");
    let document =
        text.split("\n---\n").find(|doc| doc.contains("name: predictor-synthetic")).expect("its predictor sweep");
    let seeds = document.lines().find(|line| line.starts_with("seeds:")).expect("seeds").matches(',').count() + 1;
    assert!(2 <= seeds, "the seeds' spread needs two seeds or more: {seeds}");
    let reduced = [
        ("  generate:", "  generate: { crowd: { train_cases: 4, val_cases: 2, test_cases: 2 } }"),
        ("  train:", "  train: { epochs: 1, max_batches_per_epoch: 1, max_val_batches: 1 }"),
        ("  eval:", "  eval: { max_batches: 1 }"),
    ];
    let lines: Vec<String> = document
        .lines()
        .map(|line| match reduced.iter().find(|(prefix, _)| line.starts_with(prefix)) {
            Some((_, cut)) => (*cut).to_owned(),
            None => line.to_owned(),
        })
        .collect();
    for (prefix, _) in reduced {
        assert!(document.lines().any(|line| line.starts_with(prefix)), "the sweep sets {prefix}");
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("predictor.yaml");
    std::fs::write(&file, lines.join("\n")).unwrap();
    let out = relnav()
        .current_dir(dir.path())
        .args(["quickstart", "--threads", "2", "--listen", "127.0.0.1:0", "--file"])
        .arg(&file)
        .env("RELNAV_LOG", "warn")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("| model.preset | test_min_ade | test_min_fde | ari |"), "{stdout}");
    let row = |preset: &str| stdout.lines().find(|line| line.starts_with(&format!("| {preset} |"))).map(str::to_owned);
    let (scg, full) = (row("scg").expect("an SCG row"), row("full").expect("a full row"));
    assert!(scg.contains(&format!("(n={seeds})")) && full.contains(&format!("(n={seeds})")), "{stdout}");
    assert!(scg.contains("| - (n=0) |"), "SCG has no hyperedges to score: {scg}");
    let ari_cell = full.split('|').nth(4).expect("the ari column").trim().to_owned();
    assert!(ari_cell.ends_with(&format!("(n={seeds})")), "the full model's groups are scored: {full}");
}

#[tokio::test(flavor = "multi_thread")]
async fn the_prediction_endpoint_serves_checks_and_reflects() {
    use relnav_proto::v1::predictor_client::PredictorClient;
    use relnav_proto::v1::{AgentHistory, ListModelsRequest, PredictRequest};

    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let channel = tonic::transport::Endpoint::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap();
    let mut client = PredictorClient::new(channel.clone());
    let models = client.list_models(ListModelsRequest {}).await.unwrap().into_inner().models;
    assert!(models.iter().any(|model| model.name == "constant-velocity"), "{models:?}");

    let walk = |x: f32, y: f32| AgentHistory { xy: (0..8).flat_map(|t| [x + 0.4 * t as f32, y]).collect() };
    let request = |agents: Vec<AgentHistory>, k: u32, horizon: u32| PredictRequest {
        model: "constant-velocity".into(),
        agents,
        agent_types: vec![],
        num_samples: k,
        horizon,
        seed: 0,
    };
    let reply = client.predict(request(vec![walk(0.0, 0.0), walk(0.0, 2.0), walk(5.0, 5.0)], 20, 12)).await.unwrap();
    let reply = reply.into_inner();
    assert_eq!((reply.num_samples, reply.num_agents, reply.horizon, reply.samples.len()), (20, 3, 12, 20 * 3 * 12 * 2));
    // Agent 0 of sample 0 walks on at 0.4 per step from x = 2.8.
    assert!(
        (reply.samples[0] - 3.2).abs() < 1e-5 && (reply.samples[22] - 7.6).abs() < 1e-4,
        "{:?}",
        &reply.samples[..24]
    );

    let nan = AgentHistory { xy: vec![0.0, f32::NAN, 1.0, 1.0] };
    let ragged = AgentHistory { xy: vec![0.0, 0.0] };
    let odd = AgentHistory { xy: vec![0.0, 0.0, 1.0] };
    for (bad, needle) in [
        (request(vec![], 20, 12), "at least one agent"),
        (request(vec![walk(0.0, 0.0), ragged], 20, 12), "ragged"),
        (request(vec![nan], 20, 12), "finite"),
        (request(vec![odd], 20, 12), "odd number"),
        (request(vec![walk(0.0, 0.0)], 0, 12), "num_samples"),
        (request(vec![walk(0.0, 0.0)], 101, 12), "num_samples"),
        (request(vec![walk(0.0, 0.0)], 20, 0), "horizon"),
        (request((0..257).map(|i| walk(i as f32, 0.0)).collect(), 1, 1), "at most 256"),
    ] {
        let status = client.predict(bad).await.unwrap_err();
        assert_eq!(status.code(), tonic::Code::InvalidArgument, "{status}");
        assert!(status.message().contains(needle), "{needle}: {}", status.message());
    }
    let mut unknown = request(vec![walk(0.0, 0.0)], 1, 1);
    unknown.model = "oracle".into();
    assert_eq!(client.predict(unknown).await.unwrap_err().code(), tonic::Code::NotFound);

    let mut health = tonic_health::pb::health_client::HealthClient::new(channel.clone());
    let serving = health
        .check(tonic_health::pb::HealthCheckRequest { service: "relnav.v1.Predictor".into() })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(serving.status, tonic_health::pb::health_check_response::ServingStatus::Serving as i32);

    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    let mut reflection = ServerReflectionClient::new(channel);
    let ask = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut answers = reflection.server_reflection_info(futures::stream::iter([ask])).await.unwrap().into_inner();
    let answer = answers.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = answer.message_response else { panic!("{answer:?}") };
    let names: Vec<String> = list.service.into_iter().map(|service| service.name).collect();
    assert!(
        names.contains(&"relnav.v1.Predictor".to_owned()) && names.contains(&"relnav.v1.Coordinator".to_owned()),
        "{names:?}"
    );

    let input = dir.path().join("scene.json");
    std::fs::write(
        &input,
        r#"{ "histories": [[[0, 0], [0.4, 0]], [[1, 1], [1, 1.4]]], "num_samples": 20, "horizon": 12 }"#,
    )
    .unwrap();
    let output = dir.path().join("reply.json");
    let out = relnav()
        .args(["predict", "--server", &server.grpc, "--model", "constant-velocity", "--input"])
        .arg(&input)
        .arg("--output")
        .arg(&output)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8(out.stdout).unwrap().starts_with("20 x 2 x 12 samples"));
    let written: Value = serde_json::from_str(&std::fs::read_to_string(&output).unwrap()).unwrap();
    assert_eq!(written["shape"], json!([20, 2, 12, 2]));
    assert_eq!(written["samples"][0][1][0], json!([1.0, 1.8]));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_trained_predictor_is_served_by_run_id_and_by_alias() {
    use relnav_proto::v1::predictor_client::PredictorClient;
    use relnav_proto::v1::{AgentHistory, GetModelRequest, ListModelsRequest, PredictRequest};

    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    // A relative cache folder, as the worker's default is.
    let _worker = Worker::start_in(dir.path(), &server.grpc, &["--cache", "cache"]);
    let config = json!({
        "dataset": { "name": "synthetic" },
        "generate": { "crowd": { "train_cases": 8, "val_cases": 4, "test_cases": 4 } },
        "model": { "preset": "full", "hidden": 16, "gru_hidden": 16 },
        "train": { "epochs": 1, "max_batches_per_epoch": 2, "max_val_batches": 1, "batch_size": 4 },
        "eval": { "samples": 2, "max_batches": 1 },
    });
    let submitted = submit(&server, json!({ "name": "tiny-train", "kind": "predict.train", "base": config })).await;
    let sweep_id = submitted["sweep_id"].as_i64().unwrap();
    let run_id = submitted["run_ids"][0].as_i64().unwrap();
    eventually("the run to end", Duration::from_secs(600), || async {
        let counts = sweep_counts(&server, sweep_id).await;
        (counts["succeeded"] == 1 || counts["dead"] == 1 || counts["failed"] == 1).then_some(())
    })
    .await;
    let detail = run(&server, run_id).await;
    assert_eq!(detail["status"], "succeeded", "{detail}");
    assert!(detail["artifacts"].as_array().unwrap().contains(&json!("checkpoint.best.bpk")), "{detail}");

    let mut client = PredictorClient::connect(server.grpc.clone()).await.unwrap();
    // Listed before it is ever loaded (from its checkpoint's header), as loaded after.
    let listed_first = client.list_models(ListModelsRequest {}).await.unwrap().into_inner().models;
    let info = client.get_model(GetModelRequest { model: run_id.to_string() }).await.unwrap().into_inner();
    assert_eq!(info.run_id, run_id);
    assert!(listed_first.contains(&info), "{info:?} in {listed_first:?}");
    let steps = info.history_len as usize;
    let agents: Vec<AgentHistory> =
        (0..3).map(|i| AgentHistory { xy: (0..steps).flat_map(|t| [0.3 * t as f32, i as f32]).collect() }).collect();
    let request = PredictRequest {
        model: run_id.to_string(),
        agents,
        agent_types: vec![],
        num_samples: 4,
        horizon: info.max_horizon.min(12),
        seed: 1,
    };
    let reply = client.predict(request.clone()).await.unwrap().into_inner();
    assert_eq!(reply.samples.len(), 4 * 3 * request.horizon as usize * 2);
    assert!(reply.samples.iter().all(|v| v.is_finite()));
    assert!(!reply.relations.is_empty(), "the full model reports its relations");
    assert_eq!(reply.relations[0].edge_type_probs.len(), 3 * 3 * reply.relations[0].num_edge_types as usize);
    assert_eq!(client.predict(request.clone()).await.unwrap().into_inner().samples, reply.samples, "seeded");
    let missing = client.get_model(GetModelRequest { model: "999".into() }).await.unwrap_err();
    assert_eq!(missing.code(), tonic::Code::NotFound);
    // A deadline shorter than the work: the server gives up (tonic's grpc-timeout
    // handling answers CANCELLED "Timeout expired"), and then serves the next call.
    let mut hurried = tonic::Request::new(PredictRequest { num_samples: 100, ..request.clone() });
    hurried.set_timeout(Duration::from_micros(1));
    let expired = client.predict(hurried).await.unwrap_err();
    assert!(matches!(expired.code(), tonic::Code::Cancelled | tonic::Code::DeadlineExceeded), "{expired:?}");
    assert!(client.predict(request.clone()).await.is_ok(), "served after a missed deadline");

    // An alias, set with the CLI, serves the same model under its name.
    let alias = |args: &[&str]| {
        let out = relnav().arg("alias").args(args).args(["--server", &server.rest]).output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
        )
    };
    let (ok, text) = alias(&["set", "tiny-full", &run_id.to_string()]);
    assert!(ok, "{text}");
    assert!(text.contains(&format!("tiny-full -> run {run_id}")), "{text}");
    let (ok, text) = alias(&["set", "7up", &run_id.to_string()]);
    assert!(!ok && text.contains("name") && text.contains("must start with a letter"), "{text}");
    let (ok, text) = alias(&["list"]);
    assert!(ok && text.contains("tiny-full"), "{text}");
    let info = client.get_model(GetModelRequest { model: "tiny-full".into() }).await.unwrap().into_inner();
    assert_eq!((info.name.as_str(), info.run_id), ("tiny-full", run_id));
    let listed = client.list_models(ListModelsRequest {}).await.unwrap().into_inner().models;
    let names: Vec<(&str, i64)> = listed.iter().map(|m| (m.name.as_str(), m.run_id)).collect();
    let by_id = run_id.to_string();
    for expected in [("constant-velocity", 0), ("tiny-full", run_id), (by_id.as_str(), run_id)] {
        assert!(names.contains(&expected), "{expected:?} in {names:?}");
    }
    let by_alias = client.predict(PredictRequest { model: "tiny-full".into(), ..request.clone() }).await.unwrap();
    assert_eq!(by_alias.into_inner().samples, reply.samples, "the alias serves the same run");
    let (ok, text) = alias(&["rm", "tiny-full"]);
    assert!(ok, "{text}");
    let gone = client.get_model(GetModelRequest { model: "tiny-full".into() }).await.unwrap_err();
    assert_eq!(gone.code(), tonic::Code::NotFound);
    assert!(client.get_model(GetModelRequest { model: run_id.to_string() }).await.is_ok(), "the run stays");
}

/// Waits for a process to exit, up to `timeout`; its status.
async fn exit_status(child: &mut std::process::Child, timeout: Duration) -> std::process::ExitStatus {
    eventually("the worker to exit", timeout, || {
        let status = child.try_wait().expect("try_wait");
        async move { status }
    })
    .await
}

/// The batch-scheduler options: a worker stops by itself, with status 0,
/// after `--max-runs` runs or once no run was offered for `--exit-when-idle` seconds.
#[tokio::test]
async fn a_batch_worker_stops_after_max_runs_or_once_idle_with_status_zero() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let body = json!({ "name": "batch", "kind": "test.sleep", "base": { "sleep_ms": 50 }, "seeds": [0, 1, 2] });
    let reply = reqwest::Client::new().post(format!("{}/v1/sweeps", server.rest)).json(&body).send().await.unwrap();
    let sweep = reply.json::<Value>().await.unwrap()["sweep_id"].as_i64().unwrap();
    let counts = || async { get_json(&format!("{}/v1/sweeps/{sweep}", server.rest)).await["counts"].clone() };

    let mut capped = Worker::start(&server.grpc, &["--max-runs", "2", "--sweep", &sweep.to_string()]);
    assert!(exit_status(&mut capped.child, Duration::from_secs(60)).await.success());
    assert_eq!(counts().await, json!({ "succeeded": 2, "queued": 1 }), "two runs, then it stopped");

    let started = std::time::Instant::now();
    let mut idle = Worker::start(&server.grpc, &["--exit-when-idle", "1"]);
    assert!(exit_status(&mut idle.child, Duration::from_secs(60)).await.success());
    assert_eq!(counts().await, json!({ "succeeded": 3 }), "it took the last run before idling out");
    assert!(started.elapsed() >= Duration::from_secs(1), "it waited at least the idle time");

    let mut refused = Worker::start(&server.grpc, &["--sweep", "999"]);
    let status = exit_status(&mut refused.child, Duration::from_secs(30)).await;
    assert!(!status.success(), "a worker asked to drain an unknown sweep stops with an error");
}

/// A kill -9 of the worker in the middle of a `nav.train` run costs at
/// most one checkpoint interval. The next worker resumes from the run's stored
/// `checkpoint.last.bpk`, and the run ends with every update done once in its result.
#[tokio::test(flavor = "multi_thread")]
async fn a_training_run_whose_worker_is_killed_resumes_from_its_last_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, FAST);
    let mut doomed = Worker::start(&server.grpc, &[]);
    let (updates, every, steps_per_update) = (400, 4, 16);
    let train = json!({
        "name": "killed-train",
        "kind": "nav.train",
        "base": {
            "policy": "compact",
            "ppo": { "n_envs": 2, "n_steps": 8, "epochs": 1, "minibatches": 1 },
            "train": { "total_env_steps": updates * steps_per_update, "checkpoint_every": every, "eval_episodes": 2, "select": null },
            "warm_start": null,
        },
        "requires": { "cpus": 1 },
    });
    let run_id = submit(&server, train).await["run_ids"][0].as_i64().unwrap();
    // Kill the worker once the run has stored a checkpoint past its first interval. The
    // progress fraction travels in fixed point (8/400 reads back a hair above 0.02), so it
    // is read back as the whole number of updates it stands for.
    let killed_at = eventually("a checkpoint past the first interval", Duration::from_secs(120), || async {
        let detail = run(&server, run_id).await;
        let stored = detail["artifacts"].as_array()?.iter().any(|name| name == "checkpoint.last.bpk");
        let done = (detail["progress"].as_f64()? * updates as f64).round() as u64;
        let training = detail["phase"] == "train";
        (stored && training && done > 2 * every).then_some(done)
    })
    .await;
    doomed.kill();
    assert!(killed_at < updates * 9 / 10, "the run was still early when its worker was killed ({killed_at})");
    let _survivor = Worker::start(&server.grpc, &[]);
    eventually("the run to succeed", Duration::from_secs(240), || async {
        (run(&server, run_id).await["status"] == "succeeded").then_some(())
    })
    .await;
    let detail = run(&server, run_id).await;
    let outcomes: Vec<&str> =
        detail["attempts_log"].as_array().unwrap().iter().map(|a| a["outcome"].as_str().unwrap()).collect();
    assert_eq!(outcomes, ["lost", "succeeded"], "{detail}");
    let result = &detail["result"];
    let resumed = result["details"]["resumed_after_updates"].as_u64().expect("the second attempt resumed");
    assert!(resumed >= every && resumed % every == 0, "resumed from a checkpoint boundary: {resumed}");
    // Update k's progress is shown before its checkpoint is stored, so a kill seen at k
    // finds every checkpoint before k stored: at most one interval is done again.
    assert!(resumed + every >= killed_at, "at most one interval lost: resumed after {resumed}, killed at {killed_at}");
    assert_eq!(result["metrics"]["train_updates"], json!(updates as f64), "every update done once: {result}");
}

/// Fig. 7 c of a local run: `relnav plot --dir` draws a finished
/// `relnav run predict.train --out DIR` from its files alone, no coordinator: the
/// validation curve, the losses, and a scene with its incidence map per window.
#[tokio::test(flavor = "multi_thread")]
async fn plot_draws_a_local_training_run_from_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("tiny-full");
    let config = json!({
        "dataset": { "name": "synthetic" },
        "generate": { "crowd": { "train_cases": 4, "val_cases": 2, "test_cases": 2 } },
        "model": { "preset": "full", "hidden": 8, "gru_hidden": 8, "prediction_period": 6 },
        "train": { "epochs": 2, "warmup_epochs": 1, "max_batches_per_epoch": 1, "max_val_batches": 1 },
        "eval": { "max_batches": 1, "samples": 2 },
    });
    let trained = relnav()
        .current_dir(dir.path())
        .args(["run", "predict.train", "--threads", "1", "--config", &config.to_string(), "--out"])
        .arg(&run_dir)
        .output()
        .unwrap();
    assert!(trained.status.success(), "{}", String::from_utf8_lossy(&trained.stderr));
    let figures = dir.path().join("figures");
    let plotted = relnav()
        .current_dir(dir.path())
        .args(["plot", "--windows", "1", "--samples", "2", "--server", "http://127.0.0.1:9", "--dir"])
        .arg(&run_dir)
        .arg("--out")
        .arg(&figures)
        .output()
        .unwrap();
    assert!(plotted.status.success(), "{}", String::from_utf8_lossy(&plotted.stderr));
    let written = String::from_utf8(plotted.stdout).unwrap();
    for stem in ["val-min-ade", "val-ari", "tiny-full-losses", "-incidence"] {
        let file = written.lines().find(|line| line.contains(stem) && line.ends_with(".png"));
        let file = file.unwrap_or_else(|| panic!("no {stem} PNG among {written}"));
        assert!(0 < std::fs::metadata(file).unwrap().len(), "{file} is empty");
    }
    // A folder that holds no run says which file it lacks.
    let missing = relnav().args(["plot", "--dir"]).arg(dir.path()).output().unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("output.json"), "{missing:?}");
}

/// `relnav run` reads the real datasets from `--data` (or RELNAV_DATA); without either
/// it says how to give them, and a wrong folder is named in the error.
#[tokio::test(flavor = "multi_thread")]
async fn relnav_run_names_its_data_folder() {
    let config = r#"{"dataset": {"name": "eth_ucy", "split": "hotel"}, "train": {"epochs": 1}}"#;
    let run = |data: Option<&str>| {
        let mut command = relnav();
        command.env_remove("RELNAV_DATA").args(["run", "predict.train", "--threads", "1", "--config", config]);
        if let Some(dir) = data {
            command.args(["--data", dir]);
        }
        command.output().unwrap()
    };
    let without = run(None);
    assert!(!without.status.success());
    let said = String::from_utf8_lossy(&without.stderr);
    assert!(said.contains("--data DIR") && said.contains("RELNAV_DATA"), "{said}");
    let wrong = run(Some("/nonexistent-relnav-data"));
    assert!(!wrong.status.success());
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("/nonexistent-relnav-data"), "{wrong:?}");
}

/// Whether the server closes `stream` within `wait`: a read ends (EOF or reset) rather
/// than timing out.
async fn closed_within(stream: &mut tokio::net::TcpStream, wait: Duration) -> bool {
    use tokio::io::AsyncReadExt;
    let mut buf = [0u8; 512];
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0) | Err(_)) => return true,
            // A 408 or an HTTP/2 SETTINGS frame before the close.
            Ok(Ok(_)) => continue,
        }
    }
}

/// Connections that never finish a request hold no descriptor for long: REST closes one
/// whose request head is late (nothing sent, or half a head), gRPC one without its
/// preface; past the connection bound a new one is closed at once; and the server
/// answers again once the stalled ones are gone.
#[tokio::test(flavor = "multi_thread")]
async fn stalled_connections_are_closed_and_bounded() {
    use tokio::io::AsyncWriteExt;
    use tokio::net::TcpStream;
    let dir = tempfile::tempdir().unwrap();
    let settings = ["--header-timeout-secs", "1", "--max-connections", "6"];
    let server = Server::start(&dir.path().join("relnav.db"), None, &settings);
    let (rest, grpc) = server.ports();
    let mut stalled = Vec::new();
    for k in 0..6 {
        let mut stream = TcpStream::connect(("127.0.0.1", rest)).await.unwrap();
        if k % 2 == 1 {
            stream.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n").await.unwrap();
        }
        stalled.push(stream);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut extra = TcpStream::connect(("127.0.0.1", rest)).await.unwrap();
    assert!(closed_within(&mut extra, Duration::from_millis(500)).await, "a seventh connection was kept");
    let mut silent_grpc = TcpStream::connect(("127.0.0.1", grpc)).await.unwrap();
    for stream in stalled.iter_mut().chain([&mut silent_grpc]) {
        assert!(closed_within(stream, Duration::from_secs(5)).await, "a stalled connection was kept open");
    }
    let health = reqwest::get(format!("{}/healthz", server.rest)).await.unwrap();
    assert_eq!(health.status(), 200);
    // Workers' and clients' gRPC calls go on as before.
    let client = connect(&server.grpc, &ClientAuth::anonymous(), 4 << 20).unwrap();
    let request = RegisterRequest { host: "h".into(), cores: 2, ..RegisterRequest::default() };
    client.clone().register(request).await.unwrap();
}
