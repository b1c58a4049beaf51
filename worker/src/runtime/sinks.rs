//! The worker's side of a job's context: metric points batched to
//! `ReportMetrics`, and artifacts streamed through `PutArtifact` / `GetArtifact`.
//!
//! Jobs call these from their compute thread; the gRPC calls run on the runtime.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::job::{ArtifactStore, CancelFlag, JobError, MetricSink};
use relnav_proto::v1::{ArtifactChunk, GetArtifactRequest, MetricPoint, ReportMetricsRequest, RunToken};
use sha2::{Digest, Sha256};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tonic::Code;

use super::CoordinatorClient;
use relnav_proto::ARTIFACT_CHUNK_BYTES;

/// Points per `ReportMetrics` call at most.
const BATCH: usize = 1000;
/// How long the forwarder gathers points before sending a batch.
const GATHER: Duration = Duration::from_millis(200);

/// The job's end of the metric channel.
pub struct ChannelSink(mpsc::UnboundedSender<MetricPoint>);

impl MetricSink for ChannelSink {
    fn record(&self, step: u64, name: &str, value: f64) {
        // A closed channel means the run is being dropped; the point has nowhere to go.
        let _ = self.0.send(MetricPoint { step, name: name.to_owned(), value });
    }
}

/// Sends batches of points until every sink is dropped.
pub struct MetricForwarder {
    task: JoinHandle<()>,
}

impl MetricForwarder {
    /// Starts forwarding; a stale lease marks `lost` and cancels the job.
    pub fn start(
        client: CoordinatorClient,
        run: RunToken,
        lost: Arc<AtomicBool>,
        cancel: CancelFlag,
    ) -> (ChannelSink, Self) {
        let (sender, mut receiver) = mpsc::unbounded_channel();
        let task = tokio::spawn(async move {
            let mut buffer = Vec::with_capacity(BATCH);
            while 0 < receiver.recv_many(&mut buffer, BATCH).await {
                tokio::time::sleep(GATHER).await;
                while buffer.len() < BATCH {
                    match receiver.try_recv() {
                        Ok(point) => buffer.push(point),
                        Err(_) => break,
                    }
                }
                if lost.load(Ordering::Acquire) {
                    buffer.clear();
                    continue;
                }
                let points = std::mem::take(&mut buffer);
                let request = ReportMetricsRequest { run: Some(run.clone()), points };
                match super::with_retries("report metrics", || {
                    let (mut client, request) = (client.clone(), request.clone());
                    async move { client.report_metrics(request).await }
                })
                .await
                {
                    Ok(_) => {}
                    Err(status) if status.code() == Code::FailedPrecondition => {
                        lost.store(true, Ordering::Release);
                        cancel.cancel();
                    }
                    Err(status) => tracing::warn!(run = run.run_id, "metrics dropped: {}", status.message()),
                }
            }
        });
        (ChannelSink(sender), Self { task })
    }

    /// Waits until every point sent before the sinks were dropped is delivered.
    pub async fn finish(self) {
        let _ = self.task.await;
    }
}

/// Artifacts stored through the coordinator.
pub struct GrpcArtifacts {
    client: CoordinatorClient,
    run: RunToken,
    runtime: tokio::runtime::Handle,
}

impl GrpcArtifacts {
    /// A store for `run`, making calls on `runtime`.
    pub fn new(client: CoordinatorClient, run: RunToken, runtime: tokio::runtime::Handle) -> Self {
        Self { client, run, runtime }
    }

    /// Artifact `name` of the leased run (`from_run` 0) or of a run it depends on, with
    /// its sha256, checked; `None` when not stored.
    /// A whole download is retried while the coordinator is unreachable.
    fn fetch(&self, from_run: i64, name: &str) -> Result<Option<(Vec<u8>, String)>, JobError> {
        let what = match from_run {
            0 => format!("reading artifact `{name}`"),
            run => format!("reading artifact `{name}` of run {run}"),
        };
        let download = || async {
            let Some(mut stream) = self.open(from_run, name, false).await? else { return Ok(None) };
            let mut data = Vec::new();
            let mut expected = String::new();
            while let Some(chunk) = stream.message().await? {
                if expected.is_empty() {
                    expected = chunk.sha256;
                }
                data.extend_from_slice(&chunk.data);
            }
            Ok(Some((data, expected)))
        };
        let downloaded = self.runtime.block_on(super::with_retries(&what, download));
        match downloaded.map_err(|status| job_error(&what, &status))? {
            Some((data, expected)) if hex::encode(Sha256::digest(&data)) != expected => {
                Err(JobError::Failed(format!("{what}: arrived corrupted (sha256 mismatch)")))
            }
            found => Ok(found),
        }
    }

    /// The GetArtifact stream of `name` of `from_run`, `None` when not stored.
    async fn open(
        &self,
        from_run: i64,
        name: &str,
        sha256_only: bool,
    ) -> Result<Option<tonic::Streaming<ArtifactChunk>>, tonic::Status> {
        let mut client = self.client.clone();
        let request = GetArtifactRequest { run: Some(self.run.clone()), name: name.to_owned(), from_run, sha256_only };
        match client.get_artifact(request).await {
            Ok(reply) => Ok(Some(reply.into_inner())),
            Err(status) if status.code() == Code::NotFound => Ok(None),
            Err(status) => Err(status),
        }
    }
}

/// A failed artifact call as the job sees it: the coordinator still unreachable after the
/// retries is [`JobError::Unreachable`] (the worker gives the lease back, no attempt
/// spent), anything else fails the attempt.
fn job_error(what: &str, status: &tonic::Status) -> JobError {
    let message = format!("{what}: {}", status.message());
    match super::is_transient(status) {
        true => JobError::Unreachable(message),
        false => JobError::Failed(message),
    }
}

impl ArtifactStore for GrpcArtifacts {
    fn put(&self, name: &str, bytes: &[u8]) -> Result<(), JobError> {
        let sha256 = hex::encode(Sha256::digest(bytes));
        let mut chunks: Vec<ArtifactChunk> = bytes
            .chunks(ARTIFACT_CHUNK_BYTES)
            .map(|data| ArtifactChunk { run: None, name: String::new(), sha256: String::new(), data: data.to_vec() })
            .collect();
        if chunks.is_empty() {
            chunks.push(ArtifactChunk::default());
        }
        chunks[0].run = Some(self.run.clone());
        chunks[0].name = name.to_owned();
        chunks[0].sha256 = sha256;
        let what = format!("storing artifact `{name}`");
        // Each try streams the chunks again; the coordinator stores an artifact whole or not at all.
        let upload = || {
            let (mut client, chunks) = (self.client.clone(), chunks.clone());
            async move { client.put_artifact(futures::stream::iter(chunks)).await }
        };
        self.runtime
            .block_on(super::with_retries(&what, upload))
            .map(|_| ())
            .map_err(|status| job_error(&what, &status))
    }

    fn get(&self, name: &str) -> Result<Option<Vec<u8>>, JobError> {
        Ok(self.fetch(0, name)?.map(|(data, _)| data))
    }

    fn get_from(&self, run: i64, name: &str) -> Result<Option<(Vec<u8>, String)>, JobError> {
        self.fetch(run, name)
    }

    fn sha256_from(&self, run: i64, name: &str) -> Result<Option<String>, JobError> {
        let what = format!("looking up artifact `{name}` of run {run}");
        let look_up = || async {
            let Some(mut stream) = self.open(run, name, true).await? else { return Ok(None) };
            Ok(Some(stream.message().await?.map(|chunk| chunk.sha256).unwrap_or_default()))
        };
        match self.runtime.block_on(super::with_retries(&what, look_up)).map_err(|status| job_error(&what, &status))? {
            Some(sha256) if sha256.is_empty() => Err(JobError::Failed(format!("{what}: the reply names no sha256"))),
            found => Ok(found),
        }
    }
}
