//! Bundles read without a server: a coordinator on a temporary SQLite file and loopback
//! ports, with the bundles imported into it, so `relnav table` and `relnav plot` run the
//! same code on a bundle as on a coordinator.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use relnav_worker::job::Registry;

use super::MANIFEST;
use super::check::check;
use super::files::read_dir;
use crate::auth::Auth;
use crate::client::ApiClient;
use crate::coordinator::{self, CoordinatorConfig, RunningCoordinator};
use crate::predictor::{DEFAULT_INFERENCE_THREADS, DEFAULT_MAX_MESSAGE_BYTES};
use crate::queue::{ImportReport, QueueSettings};

/// Bundles imported into a coordinator of their own, until [`LocalBundles::close`].
pub struct LocalBundles {
    /// A client of that coordinator's REST API.
    pub client: ApiClient,
    /// What each bundle's import did, in the order given.
    pub reports: Vec<ImportReport>,
    coordinator: RunningCoordinator,
    _dir: tempfile::TempDir,
}

/// Whether `path` is a bundle's folder (it holds a manifest).
pub fn is_bundle(path: &Path) -> bool {
    path.join(MANIFEST).is_file()
}

impl LocalBundles {
    /// Imports `dirs` into a fresh coordinator of `registry`'s kinds (checked as
    /// `relnav import` would be).
    pub async fn open(dirs: &[PathBuf], registry: Registry) -> anyhow::Result<Self> {
        let dir = tempfile::tempdir().context("creating a temporary folder")?;
        let loopback: SocketAddr = "127.0.0.1:0".parse().expect("a literal address");
        let coordinator = coordinator::start(CoordinatorConfig {
            db_path: dir.path().join("bundles.db"),
            rest_addr: loopback,
            grpc_addr: loopback,
            auth: Auth::default(),
            queue: QueueSettings::standard(crate::CODE_VERSION),
            registry,
            max_body_bytes: 4 << 20,
            max_grpc_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
            reap_interval: Duration::from_secs(3600),
            inference_threads: DEFAULT_INFERENCE_THREADS,
            connections: Default::default(),
        })
        .await?;
        let mut reports = Vec::with_capacity(dirs.len());
        for bundle in dirs {
            let queue = coordinator.queue().clone();
            let limits = queue.settings().bundle;
            let path = bundle.clone();
            let checked = tokio::task::spawn_blocking(move || {
                let (manifest, files) = read_dir(&path, &limits)?;
                anyhow::Ok(check(manifest, files, queue.registry(), &limits)?)
            })
            .await?
            .with_context(|| format!("{}", bundle.display()))?;
            let report = coordinator.queue().import(&checked).await.with_context(|| format!("{}", bundle.display()))?;
            reports.push(report);
        }
        let client = ApiClient::new(&coordinator.rest_url(), Auth::default());
        Ok(Self { client, reports, coordinator, _dir: dir })
    }

    /// The bundles' sweeps (their ids here), in order, each once.
    pub fn sweeps(&self) -> Vec<i64> {
        unique(self.reports.iter().flat_map(|report| &report.sweeps).map(|sweep| sweep.id))
    }

    /// The id here of run `bundle_id` of the first bundle that holds one.
    pub fn run_id(&self, bundle_id: i64) -> Option<i64> {
        self.reports.iter().find_map(|report| report.run_id(bundle_id))
    }

    /// Every run of the bundles (ids here), in order, each once.
    pub fn runs(&self) -> Vec<i64> {
        unique(self.reports.iter().flat_map(|report| &report.runs).map(|run| run.id))
    }

    /// Stops the coordinator and removes its database.
    pub async fn close(self) -> anyhow::Result<()> {
        self.coordinator.shutdown().await
    }
}

/// `ids` in order, each once.
fn unique(ids: impl Iterator<Item = i64>) -> Vec<i64> {
    let mut seen = std::collections::HashSet::new();
    ids.filter(|id| seen.insert(*id)).collect()
}
