//! Shared test fixtures: fresh file-backed queues, and real `relnav` processes on
//! loopback with their addresses read from the server's first line.
//!
//! Every test gets its own temporary folder, so tests never share state.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use relnav_server::db::Db;
use relnav_server::queue::{Queue, QueueSettings};
use relnav_server::sweep::{Format, SweepSpec};
use relnav_worker::job::Registry;

/// A queue over a fresh database file, with test kinds and quick backoff.
pub async fn queue() -> (Queue, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let queue = queue_at(dir.path(), settings()).await;
    (queue, dir)
}

/// Queue settings fit for tests: 2 s leases, 50 ms backoff base.
pub fn settings() -> QueueSettings {
    let mut settings = QueueSettings::standard("test");
    settings.lease = Duration::from_secs(2);
    settings.heartbeat_interval = Duration::from_millis(500);
    settings.backoff_base = Duration::from_millis(50);
    settings.backoff_cap = Duration::from_millis(400);
    settings.max_runs_per_sweep = 100;
    settings
}

/// A queue over the database in `dir`.
pub async fn queue_at(dir: &Path, settings: QueueSettings) -> Queue {
    let db = Db::open(&dir.join("relnav.db")).await.expect("the database opens");
    Queue::new(db, settings, Registry::with_test_kinds())
}

/// A sweep spec from YAML.
pub fn spec(yaml: &str) -> SweepSpec {
    SweepSpec::parse(yaml.as_bytes(), Format::Yaml).expect("a valid spec")
}

/// Polls `check` every 50 ms until it returns `Some`, or panics after `timeout`.
pub async fn eventually<T, F, Fut>(what: &str, timeout: Duration, mut check: F) -> T
where
    F: FnMut() -> Fut,
    Fut: Future<Output = Option<T>>,
{
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(value) = check().await {
            return value;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// The `relnav` binary under test.
pub fn relnav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_relnav"))
}

/// A `relnav server` process.
pub struct Server {
    pub child: Child,
    pub rest: String,
    pub grpc: String,
    pub db: PathBuf,
}

impl Server {
    /// Starts a server on `db` with the test kinds, ephemeral ports (unless
    /// given) and `extra` flags.
    pub fn start(db: &Path, ports: Option<(u16, u16)>, extra: &[&str]) -> Self {
        let (rest, grpc) = ports.unwrap_or((0, 0));
        let mut child = relnav()
            .args(["server", "--test-kinds", "--db"])
            .arg(db)
            .args(["--listen", &format!("127.0.0.1:{rest}"), "--grpc-listen", &format!("127.0.0.1:{grpc}")])
            .args(extra)
            .env("RELNAV_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("relnav server starts");
        let stdout = child.stdout.take().expect("stdout is piped");
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line).expect("the server prints its addresses");
        let field = |name: &str| {
            line.split_whitespace()
                .find_map(|part| part.strip_prefix(&format!("{name}=")))
                .unwrap_or_else(|| panic!("no {name}= in `{line}`"))
                .to_owned()
        };
        Self {
            rest: format!("http://{}", field("rest")),
            grpc: format!("http://{}", field("grpc")),
            child,
            db: db.into(),
        }
    }

    /// The bound ports, to restart on the same ones.
    pub fn ports(&self) -> (u16, u16) {
        let port = |url: &str| url.rsplit(':').next().and_then(|p| p.parse().ok()).expect("a port");
        (port(&self.rest), port(&self.grpc))
    }

    /// kill -9.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A `relnav worker` process.
pub struct Worker {
    pub child: Child,
}

impl Worker {
    /// Starts a worker against `grpc` with the test kinds.
    pub fn start(grpc: &str, extra: &[&str]) -> Self {
        Self::start_in(Path::new("."), grpc, extra)
    }

    /// Starts a worker in the folder `cwd`.
    pub fn start_in(cwd: &Path, grpc: &str, extra: &[&str]) -> Self {
        let child = relnav()
            .current_dir(cwd)
            .args(["worker", "--test-kinds", "--threads", "1", "--coordinator", grpc])
            .args(extra)
            .env("RELNAV_LOG", "warn")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("relnav worker starts");
        Self { child }
    }

    /// kill -9.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.kill();
    }
}

/// GET a JSON document.
pub async fn get_json(url: &str) -> serde_json::Value {
    reqwest::get(url).await.expect("GET succeeds").json().await.expect("a JSON reply")
}

/// POSTs a sweep as JSON; it must be accepted (201).
pub async fn submit(server: &Server, body: serde_json::Value) -> serde_json::Value {
    let response = reqwest::Client::new().post(format!("{}/v1/sweeps", server.rest)).json(&body).send().await.unwrap();
    assert_eq!(response.status(), 201);
    response.json().await.unwrap()
}

/// A sweep's runs counted by status.
pub async fn sweep_counts(server: &Server, sweep_id: i64) -> serde_json::Value {
    get_json(&format!("{}/v1/sweeps/{sweep_id}", server.rest)).await["counts"].clone()
}

/// Waits until `n` of a sweep's runs have `status`.
pub async fn wait_for_count(server: &Server, sweep_id: i64, status: &str, n: u64, timeout: Duration) {
    eventually(&format!("{n} runs {status}"), timeout, || async {
        (sweep_counts(server, sweep_id).await[status].as_u64() == Some(n)).then_some(())
    })
    .await;
}
