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
use support::{Server, Worker, get_json, relnav, submit, wait_for_count};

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

fn sha256(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

#[tokio::test(flavor = "multi_thread")]
async fn an_exported_sweep_holds_its_runs_series_and_artifacts_and_exports_the_same_bytes_again() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("relnav.db"), None, &[]);
    let sweep = json!({
        "name": "bundled",
        "kind": "test.sleep",
        "base": { "steps": 4, "noise": 0.5, "artifact_bytes": 3000 },
        "grid": { "value": [1.0, 2.5] },
        "seeds": [0, 1],
    });
    let sweep_id = submit(&server, sweep).await["sweep_id"].as_i64().unwrap();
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
    // A folder holding anything else is never written into.
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "mine").unwrap();
    let refused = export(&server, "bundled", &other, "final");
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("not a bundle's"), "{refused:?}");
    assert_eq!(std::fs::read_to_string(other.join("notes.txt")).unwrap(), "mine");
}
