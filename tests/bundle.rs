//! Result bundles end to end: a sweep finished by a real worker is exported by
//! `relnav export`; the bundle holds every run's config, result, metric series and the
//! chosen artifacts with their hashes, and the same database exports the same bytes.

mod support;

use std::collections::BTreeMap;
use std::io::Read as _;
use std::path::Path;
use std::time::Duration;

use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use support::{Server, Worker, get_json, relnav, submit, sweep_counts, wait_for_count};

/// Every file under `dir` by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(folder) = stack.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            match path.is_dir() {
                true => stack.push(path),
                false => {
                    let relative = path.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/");
                    out.insert(relative, std::fs::read(&path).unwrap());
                }
            }
        }
    }
    out
}

fn export(server: &Server, sweep: &str, out: &Path, artifacts: &str) -> std::process::Output {
    relnav()
        .args(["export", sweep, "--artifacts", artifacts, "--server", &server.rest, "--out"])
        .arg(out)
        .output()
        .expect("relnav export runs")
}

fn export_with(server: &Server, sweep: &str, out: &Path, options: &[&str]) -> std::process::Output {
    relnav()
        .args(["export", sweep, "--artifacts", "final", "--server", &server.rest, "--out"])
        .arg(out)
        .args(options)
        .output()
        .expect("relnav export runs")
}

fn thin_bundle(dir: &Path, out: &Path, options: &[&str]) -> std::process::Output {
    relnav().arg("thin").arg(dir).arg("--out").arg(out).args(options).output().expect("relnav thin runs")
}

fn sha256(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

/// Four test.sleep runs (two values, two seeds), each with metric points and an artifact.
fn bundled_sweep() -> Value {
    json!({
        "name": "bundled",
        "kind": "test.sleep",
        "base": { "steps": 4, "noise": 0.5, "artifact_bytes": 3000 },
        "grid": { "value": [1.0, 2.5] },
        "seeds": [0, 1],
    })
}

#[tokio::test(flavor = "multi_thread")]
async fn an_exported_sweep_holds_its_runs_series_and_artifacts_and_exports_the_same_bytes_again() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let sweep_id = submit(&server, bundled_sweep()).await["sweep_id"].as_i64().unwrap();
    let _worker = Worker::start(&server.grpc, &[]);
    wait_for_count(&server, sweep_id, "succeeded", 4, Duration::from_secs(60)).await;

    let (first, second) = (dir.path().join("first"), dir.path().join("second"));
    for out in [&first, &second, &first] {
        let output = export(&server, "bundled", out, "final");
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    }
    let bundle = files(&first);
    assert_eq!(bundle, files(&second), "two exports of one database differ");

    let manifest: Value = serde_json::from_slice(&bundle["manifest.json"]).unwrap();
    assert_eq!((manifest["format"].as_str(), manifest["format_version"].as_u64()), (Some("relnav-bundle"), Some(1)));
    let runs = manifest["runs"].as_array().unwrap();
    let ids: Vec<i64> = runs.iter().map(|r| r["id"].as_i64().unwrap()).collect();
    assert_eq!(manifest["sweeps"][0]["runs"], json!(ids));
    assert_eq!(manifest["sweeps"][0]["spec"]["base"]["steps"], json!(4));
    assert_eq!(bundle.len(), 1 + 2 * runs.len(), "{:?}", bundle.keys().collect::<Vec<_>>());
    for run in runs {
        let id = run["id"].as_i64().unwrap();
        let stored = get_json(&format!("{}/v1/runs/{id}", server.rest)).await;
        for field in ["kind", "seed", "status", "config", "config_hash", "result"] {
            assert_eq!(run[field], stored[field], "run {id}: {field}");
        }
        assert_eq!(run["attempts_log"][0]["worker_id"], stored["attempts_log"][0]["worker_id"]);
        // The series: its hash, and as many points as the run reported.
        let series = &run["series"];
        let packed = &bundle[series["path"].as_str().unwrap()];
        assert_eq!(series["sha256"].as_str(), Some(sha256(packed).as_str()));
        let mut text = String::new();
        flate2::read::GzDecoder::new(&packed[..]).read_to_string(&mut text).unwrap();
        let metrics = get_json(&format!("{}/v1/runs/{id}/series", server.rest)).await;
        let points: usize =
            metrics["series"].as_array().unwrap().iter().map(|s| s["steps"].as_array().unwrap().len()).sum();
        assert_eq!(text.lines().count(), 1 + points, "{text}");
        assert!(text.starts_with("step\tname\tvalue\n"));
        // The artifact: the coordinator's bytes.
        let artifact = &run["artifacts"][0];
        assert_eq!(artifact["name"], json!("blob.bin"));
        let bytes = reqwest::get(format!("{}/v1/runs/{id}/artifacts/blob.bin", server.rest))
            .await
            .unwrap()
            .bytes()
            .await
            .unwrap();
        assert_eq!(bundle[artifact["path"].as_str().unwrap()], bytes.to_vec());
        assert_eq!(artifact["sha256"].as_str(), Some(sha256(&bytes).as_str()));
    }

    // Without artifacts: the manifest and the series only.
    let bare = dir.path().join("bare");
    assert!(export(&server, "bundled", &bare, "none").status.success());
    assert_eq!(files(&bare).len(), 1 + runs.len());
    assert!(manifest.get("thinning").is_none(), "an export that leaves nothing out says nothing of thinning");

    // Thinned: each series keeps its first and last point, only the named artifact comes.
    let thin = dir.path().join("thin");
    let thinned = export_with(&server, "bundled", &thin, &["--artifact", "blob.bin", "--series-max-points", "2"]);
    assert!(thinned.status.success(), "{}", String::from_utf8_lossy(&thinned.stderr));
    let thin_files = files(&thin);
    let thin_manifest: Value = serde_json::from_slice(&thin_files["manifest.json"]).unwrap();
    assert_eq!(thin_manifest["thinning"], json!({ "artifact_names": ["blob.bin"], "series_max_points": 2 }));
    assert_eq!(thin_manifest["runs"].as_array().unwrap().len(), runs.len());
    for run in thin_manifest["runs"].as_array().unwrap() {
        let mut text = String::new();
        let packed = &thin_files[run["series"]["path"].as_str().unwrap()];
        flate2::read::GzDecoder::new(&packed[..]).read_to_string(&mut text).unwrap();
        // test.sleep reports loss 1 / (step + 1) at steps 0..4.
        assert_eq!(text, "step\tname\tvalue\n0\tloss\t1\n3\tloss\t0.25\n");
        assert_eq!(run["artifacts"][0]["name"], json!("blob.bin"));
        assert_eq!(run["result"], runs.iter().find(|r| r["id"] == run["id"]).unwrap()["result"]);
    }
    // `relnav thin` of the whole bundle writes the thinned export's bytes.
    let rethinned = dir.path().join("rethinned");
    let output = thin_bundle(&first, &rethinned, &["--artifact", "blob.bin", "--series-max-points", "2"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(files(&rethinned), thin_files, "thinning a bundle differs from a thinned export");
    // It only narrows, and never writes over its source.
    let wider = thin_bundle(&bare, &dir.path().join("wider"), &["--artifacts", "final"]);
    assert!(String::from_utf8_lossy(&wider.stderr).contains("carries only `none`"), "{wider:?}");
    let onto_itself = thin_bundle(&first, &first, &["--series-max-points", "2"]);
    assert!(String::from_utf8_lossy(&onto_itself.stderr).contains("another folder"), "{onto_itself:?}");
    assert_eq!(files(&first), bundle);
    let tampered = dir.path().join("tampered");
    for (path, bytes) in &bundle {
        let target = tampered.join(path);
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        let mut bytes = bytes.clone();
        if path.ends_with("blob.bin") {
            bytes[0] ^= 1;
        }
        std::fs::write(target, bytes).unwrap();
    }
    let refused = thin_bundle(&tampered, &dir.path().join("from-tampered"), &[]);
    assert!(String::from_utf8_lossy(&refused.stderr).contains("does not match its sha256"), "{refused:?}");

    // An artifact name no run has is refused before anything is written.
    let typo = dir.path().join("typo");
    let refused = export_with(&server, "bundled", &typo, &["--artifact", "blob.bni"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--artifact blob.bni"), "{refused:?}");
    assert!(!typo.exists());

    // A folder holding anything else is never written into.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let refused = export(&server, "bundled", &other, "final");
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not a bundle's"), "{refused:?}");
    assert_eq!(std::fs::read_to_string(other.join("notes.txt")).unwrap(), "mine");
}

fn import(server: &Server, dir: &Path) -> std::process::Output {
    relnav().args(["import", "--server", &server.rest]).arg(dir).output().expect("relnav import runs")
}

fn table(source: &[&str]) -> String {
    let output = relnav()
        .args(["table", "--test-kinds", "--rows", "value", "--metric", "value,steps", "--format", "csv"])
        .args(source)
        .output()
        .expect("relnav table runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8(output.stdout).unwrap()
}

/// Runs, sweeps and metric points stored by `server`.
async fn stored(server: &Server) -> (usize, usize, usize) {
    let runs = get_json(&format!("{}/v1/runs?limit=1000", server.rest)).await["runs"].as_array().unwrap().clone();
    let mut points = 0;
    for run in &runs {
        let id = run["id"].as_i64().unwrap();
        let series = get_json(&format!("{}/v1/runs/{id}/series", server.rest)).await;
        points +=
            series["series"].as_array().unwrap().iter().map(|s| s["steps"].as_array().unwrap().len()).sum::<usize>();
    }
    let sweeps = get_json(&format!("{}/v1/sweeps", server.rest)).await.as_array().unwrap().len();
    (runs.len(), sweeps, points)
}

/// A finished sweep of four runs on a server of its own, exported to `dir/bundle`.
async fn finished_bundle(dir: &Path) -> (Server, std::path::PathBuf) {
    let server = Server::start(&dir.join("source.db"), None, &[]);
    let sweep_id = submit(&server, bundled_sweep()).await["sweep_id"].as_i64().unwrap();
    let worker = Worker::start(&server.grpc, &[]);
    wait_for_count(&server, sweep_id, "succeeded", 4, Duration::from_secs(60)).await;
    drop(worker);
    let bundle = dir.join("bundle");
    let output = export(&server, "bundled", &bundle, "final");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    (server, bundle)
}

#[tokio::test(flavor = "multi_thread")]
async fn an_imported_bundle_prints_the_same_table_exports_the_same_bytes_and_imports_once() {
    let dir = tempfile::tempdir().unwrap();
    let (source, bundle) = finished_bundle(dir.path()).await;
    let target = Server::start(&dir.path().join("target.db"), None, &[]);

    let first = import(&target, &bundle);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    assert!(String::from_utf8_lossy(&first.stdout).contains("4 runs: 4 added"), "{first:?}");
    let expected = table(&["bundled", "--server", &source.rest]);
    assert!(expected.contains("\n2.5,,value,"), "{expected}");
    assert_eq!(table(&["bundled", "--server", &target.rest]), expected);
    assert_eq!(table(&[bundle.to_str().unwrap()]), expected, "read without a server");

    // Everything a bundle holds came across: exported again, the same bytes.
    let again = dir.path().join("again");
    assert!(export(&target, "bundled", &again, "final").status.success());
    assert_eq!(files(&again), files(&bundle));

    let before = stored(&target).await;
    assert_eq!(before, stored(&source).await);
    let second = import(&target, &bundle);
    assert!(second.status.success(), "{}", String::from_utf8_lossy(&second.stderr));
    assert!(
        String::from_utf8_lossy(&second.stdout)
            .contains("1 sweeps (0 new); 4 runs: 0 added, 0 completed, 0 filled, 4 kept"),
        "{second:?}"
    );
    assert_eq!(stored(&target).await, before, "a second import stored something");

    // An import cut short while it wrote a run's points: importing again writes the rest.
    let db = sqlx::SqlitePool::connect(&format!("sqlite://{}", target.db.display())).await.unwrap();
    sqlx::query("DELETE FROM metrics WHERE rowid IN (SELECT rowid FROM metrics ORDER BY rowid DESC LIMIT 3)")
        .execute(&db)
        .await
        .unwrap();
    assert_eq!(stored(&target).await.2, before.2 - 3);
    assert!(import(&target, &bundle).status.success());
    assert_eq!(stored(&target).await, before, "the cut series was not finished");
    assert!(export(&target, "bundled", &again, "final").status.success());
    assert_eq!(files(&again), files(&bundle));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_finished_imported_run_completes_the_queued_one_a_submission_made() {
    let dir = tempfile::tempdir().unwrap();
    let (_source, bundle) = finished_bundle(dir.path()).await;
    let target = Server::start(&dir.path().join("target.db"), None, &[]);
    // The same sweep submitted here first (no worker): four queued runs.
    let manifest: Value = serde_json::from_slice(&std::fs::read(bundle.join("manifest.json")).unwrap()).unwrap();
    let sweep_id = submit(&target, manifest["sweeps"][0]["spec"].clone()).await["sweep_id"].as_i64().unwrap();
    let imported = import(&target, &bundle);
    assert!(imported.status.success(), "{}", String::from_utf8_lossy(&imported.stderr));
    assert!(
        String::from_utf8_lossy(&imported.stdout).contains("1 sweeps (0 new); 4 runs: 0 added, 4 completed"),
        "{imported:?}"
    );
    assert_eq!(sweep_counts(&target, sweep_id).await["succeeded"], json!(4));
    let runs = get_json(&format!("{}/v1/runs?sweep={sweep_id}", target.rest)).await;
    let id = runs["runs"][0]["id"].as_i64().unwrap();
    let artifact = reqwest::get(format!("{}/v1/runs/{id}/artifacts/blob.bin", target.rest)).await.unwrap();
    assert_eq!(artifact.status(), 200);
}

/// A change made to a bundle's copy: its folder and its manifest.
type Edit = Box<dyn FnOnce(&Path, &mut Value)>;

/// A copy of `bundle` at `dir/name`, changed by `edit` (given the copy's folder and
/// its manifest, which is written back).
fn altered(bundle: &Path, dir: &Path, name: &str, edit: impl FnOnce(&Path, &mut Value)) -> std::path::PathBuf {
    let copy = dir.join(name);
    for (path, bytes) in files(bundle) {
        let target = copy.join(&path);
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::write(target, bytes).unwrap();
    }
    let mut manifest: Value = serde_json::from_slice(&std::fs::read(copy.join("manifest.json")).unwrap()).unwrap();
    edit(&copy, &mut manifest);
    std::fs::write(copy.join("manifest.json"), serde_json::to_vec_pretty(&manifest).unwrap()).unwrap();
    copy
}

#[tokio::test(flavor = "multi_thread")]
async fn a_bad_bundle_is_refused_whole_in_one_line_and_stores_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (_source, bundle) = finished_bundle(dir.path()).await;
    let target = Server::start(&dir.path().join("target.db"), None, &[]);
    let artifact = |manifest: &Value| manifest["runs"][1]["artifacts"][0]["path"].as_str().unwrap().to_owned();
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "truncated",
            Box::new(move |copy, m| {
                let path = copy.join(artifact(m));
                let bytes = std::fs::read(&path).unwrap();
                std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
            }),
            "truncated",
        ),
        (
            "tampered",
            Box::new(move |copy, m| {
                let path = copy.join(artifact(m));
                let mut bytes = std::fs::read(&path).unwrap();
                bytes[10] ^= 0xff;
                std::fs::write(&path, bytes).unwrap();
            }),
            "sha256",
        ),
        ("future", Box::new(|_, m| m["format_version"] = json!(99)), "format_version 99"),
        (
            "foreign",
            Box::new(|_, m| *m = serde_json::from_str(&m.to_string().replace("test.sleep", "foo.bar")).unwrap()),
            "kind \"foo.bar\"",
        ),
        (
            "twice",
            Box::new(|_, m| {
                let run = m["runs"][0].clone();
                m["runs"].as_array_mut().unwrap().push(run);
            }),
            "twice",
        ),
        ("outside", Box::new(|_, m| m["runs"][2]["depends_on"] = json!([999])), "depends on run 999"),
        ("parent", Box::new(|_, m| m["runs"][0]["series"]["path"] = json!("../../source.db")), "not a path inside"),
        ("absolute", Box::new(|_, m| m["runs"][0]["series"]["path"] = json!("/etc/passwd")), "not a path inside"),
        (
            "symlink",
            Box::new(move |copy, m| {
                let path = copy.join(artifact(m));
                let real = copy.join("elsewhere.bin");
                std::fs::rename(&path, &real).unwrap();
                std::os::unix::fs::symlink(&real, &path).unwrap();
            }),
            "symbolic link",
        ),
        ("bad config", Box::new(|_, m| m["runs"][0]["config"]["steps"] = json!("four")), "run 1: its config"),
    ];
    for (name, edit, expected) in cases {
        let copy = altered(&bundle, dir.path(), name, edit);
        let refused = import(&target, &copy);
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert!(!refused.status.success(), "{name}: imported");
        assert!(stderr.contains(expected), "{name}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{name}: {stderr}");
        assert_eq!(stored(&target).await, (0, 0, 0), "{name}: something was stored");
    }
    // A path in the manifest that leaves the bundle, sent as the API takes it.
    let mut body: Value = serde_json::from_str(&format!(
        "{{\"manifest\": {}, \"files\": {{}}}}",
        std::fs::read_to_string(bundle.join("manifest.json")).unwrap()
    ))
    .unwrap();
    body["manifest"]["runs"][0]["series"]["path"] = json!("runs/1/../../../etc/passwd");
    let reply = reqwest::Client::new().post(format!("{}/v1/imports", target.rest)).json(&body).send().await.unwrap();
    assert_eq!(reply.status(), 422);
    let error: Value = reply.json().await.unwrap();
    assert!(error["error"].as_str().unwrap().contains("is not \"runs/1/metrics.tsv.gz\""), "{error}");
    assert_eq!(stored(&target).await, (0, 0, 0));
    assert_eq!(reqwest::get(format!("{}/healthz", target.rest)).await.unwrap().status(), 200);
}

const FAST: &[&str] = &["--lease-secs", "2", "--heartbeat-secs", "0.3", "--backoff-base-ms", "50"];

/// A nav.train sweep small enough for a test, long enough to be stopped halfway.
fn training(updates: u64, every: u64) -> Value {
    json!({
        "name": "moved-train",
        "kind": "nav.train",
        "base": {
            "policy": "compact",
            "ppo": { "n_envs": 2, "n_steps": 8, "epochs": 1, "minibatches": 1 },
            "train": { "total_env_steps": updates * 16, "checkpoint_every": every, "eval_episodes": 2, "select": null },
            "warm_start": null,
        },
        "requires": { "cpus": 1 },
    })
}

async fn finished_result(server: &Server, run_id: i64) -> Value {
    support::eventually("the run to succeed", Duration::from_secs(300), || async {
        let detail = get_json(&format!("{}/v1/runs/{run_id}", server.rest)).await;
        (detail["status"] == "succeeded").then_some(detail["result"].clone())
    })
    .await
}

/// A run moved between coordinators mid-training: exported with its last checkpoint from
/// the coordinator whose worker died, imported into a fresh one, and finished there by
/// another worker, it ends as the same run trained without a stop (its wall time aside).
#[tokio::test(flavor = "multi_thread")]
async fn a_training_run_exported_halfway_finishes_elsewhere_as_the_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let (updates, every) = (200, 4);
    let source = Server::start(&dir.path().join("source.db"), None, FAST);
    let run_id = submit(&source, training(updates, every)).await["run_ids"][0].as_i64().unwrap();
    let mut doomed = Worker::start(&source.grpc, &[]);
    support::eventually("a checkpoint past the first interval", Duration::from_secs(120), || async {
        let detail = get_json(&format!("{}/v1/runs/{run_id}", source.rest)).await;
        let stored = detail["artifacts"].as_array()?.iter().any(|name| name == "checkpoint.last.bpk");
        let training = detail["phase"] == "train";
        (stored && training && detail["progress"].as_f64()? > 2.0 * every as f64 / updates as f64).then_some(())
    })
    .await;
    doomed.kill();
    let bundle = dir.path().join("halfway");
    let exported = export(&source, "moved-train", &bundle, "all");
    assert!(exported.status.success(), "{}", String::from_utf8_lossy(&exported.stderr));
    let manifest: Value = serde_json::from_slice(&std::fs::read(bundle.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["runs"][0]["status"], json!("leased"), "exported while its worker's lease stood");
    // `resume` carries an unfinished run whole, as `all` does, whatever the thinning asks.
    let resumable = dir.path().join("resumable");
    let thinned = relnav()
        .args(["export", "moved-train", "--artifacts", "resume", "--series-max-points", "2"])
        .args(["--artifact", "checkpoint.last.bpk", "--server", &source.rest, "--out"])
        .arg(&resumable)
        .output()
        .expect("relnav export runs");
    assert!(thinned.status.success(), "{}", String::from_utf8_lossy(&thinned.stderr));
    let (mut whole, mut resume) = (files(&bundle), files(&resumable));
    let resume_manifest: Value = serde_json::from_slice(&resume.remove("manifest.json").unwrap()).unwrap();
    whole.remove("manifest.json");
    assert_eq!(resume, whole, "a resume export left out part of an unfinished run");
    assert_eq!((&resume_manifest["artifacts"], &resume_manifest["runs"]), (&json!("resume"), &manifest["runs"]));
    let rethinned = dir.path().join("rethinned");
    let output = thin_bundle(&resumable, &rethinned, &["--series-max-points", "2"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(files(&rethinned), files(&resumable), "thinning a resume bundle thinned an unfinished run");

    let target = Server::start(&dir.path().join("target.db"), None, FAST);
    let imported = import(&target, &resumable);
    assert!(imported.status.success(), "{}", String::from_utf8_lossy(&imported.stderr));
    let moved = get_json(&format!("{}/v1/runs?limit=10", target.rest)).await["runs"][0]["id"].as_i64().unwrap();
    let _worker = Worker::start(&target.grpc, &[]);
    let resumed = finished_result(&target, moved).await;
    assert!(resumed["details"]["resumed_after_updates"].as_u64().is_some_and(|n| n >= every), "{resumed}");

    let reference = Server::start(&dir.path().join("reference.db"), None, FAST);
    let reference_id = submit(&reference, training(updates, every)).await["run_ids"][0].as_i64().unwrap();
    let _reference_worker = Worker::start(&reference.grpc, &[]);
    let uninterrupted = finished_result(&reference, reference_id).await;
    let without_time = |result: &Value| {
        let mut metrics = result["metrics"].clone();
        metrics.as_object_mut().unwrap().remove("train_seconds");
        (metrics, result["details"]["eval"].clone())
    };
    assert_eq!(without_time(&resumed), without_time(&uninterrupted));
}

/// Results travel as JSON text (REST, bundles, imports) and must read back as the same
/// f64. serde_json's default parser may miss by an ulp; test builds never show it,
/// because a dev-dependency (jsonschema) turns the exact parser on for them alone, so
/// the workspace has to ask for it for release builds too.
#[test]
fn release_builds_parse_floats_exactly() {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml")).unwrap();
    let line = manifest.lines().find(|line| line.starts_with("serde_json")).expect("a serde_json dependency");
    assert!(line.contains("float_roundtrip"), "the workspace's serde_json lacks float_roundtrip: {line}");
    let exact: f64 = serde_json::from_str("0.18671642675995825").unwrap();
    assert_eq!(exact.to_string(), "0.18671642675995825");
}
