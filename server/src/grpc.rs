//! The `relnav.v1.Coordinator` gRPC service that workers call, over the queue.
//!
//! Stale lease tokens map to FAILED_PRECONDITION, unknown ids to NOT_FOUND and
//! bad arguments to INVALID_ARGUMENT; messages are size-limited by the server.

use std::pin::Pin;
use std::time::Duration;

use futures::{Stream, StreamExt};
use relnav_proto::v1::coordinator_server::Coordinator;
use relnav_proto::v1::{
    ArtifactChunk, ClaimReply, ClaimRequest, CompleteReply, CompleteRequest, FailReply, FailRequest,
    GetArtifactRequest, HeartbeatReply, HeartbeatRequest, Lease, PutArtifactReply, RegisterReply, RegisterRequest,
    ReleaseReply, ReleaseRequest, ReportMetricsReply, ReportMetricsRequest, RunToken,
};
use relnav_worker::job::JobOutput;
use sha2::{Digest, Sha256};
use tonic::{Request, Response, Status, Streaming};

use crate::auth::Auth;
use crate::queue::{Failure, Offer, Queue, QueueError, WorkerInfo};
use crate::reported;
/// The longest a Claim may wait.
pub const MAX_CLAIM_WAIT: Duration = Duration::from_secs(60);

/// The service.
#[derive(Clone)]
pub struct CoordinatorService {
    queue: Queue,
}

impl CoordinatorService {
    /// A service over `queue`.
    pub fn new(queue: Queue) -> Self {
        Self { queue }
    }
}

/// The interceptor that checks the bearer token of every gRPC call.
pub fn interceptor(auth: Auth) -> impl FnMut(Request<()>) -> Result<Request<()>, Status> + Clone {
    move |request: Request<()>| {
        let header = request.metadata().get("authorization").map(|value| value.as_bytes());
        match auth.check_header(header) {
            Ok(()) => Ok(request),
            Err(err) => Err(Status::unauthenticated(err.to_string())),
        }
    }
}

fn status(err: QueueError) -> Status {
    match err {
        QueueError::NotFound(what) => Status::not_found(format!("{what} not found")),
        QueueError::StaleLease { .. } => Status::failed_precondition(err.to_string()),
        QueueError::Invalid(spec) => Status::invalid_argument(spec.to_string()),
        QueueError::Conflict(message) => Status::failed_precondition(message),
        QueueError::Forbidden(message) => Status::permission_denied(message),
        QueueError::Exhausted(message) => Status::resource_exhausted(message),
        QueueError::Db(db) => {
            tracing::error!("database error in gRPC call: {db}");
            Status::internal("database error")
        }
    }
}

fn token(run: Option<RunToken>) -> Result<RunToken, Status> {
    match run {
        Some(run) if !run.lease_token.is_empty() => Ok(run),
        _ => Err(Status::invalid_argument("run id and lease token are required")),
    }
}

type ChunkStream = Pin<Box<dyn Stream<Item = Result<ArtifactChunk, Status>> + Send>>;

#[tonic::async_trait]
impl Coordinator for CoordinatorService {
    async fn register(&self, request: Request<RegisterRequest>) -> Result<Response<RegisterReply>, Status> {
        let request = request.into_inner();
        if request.cores == 0 {
            return Err(Status::invalid_argument("cores must be at least 1"));
        }
        for (field, value) in [
            ("name", &request.name),
            ("host", &request.host),
            ("code_version", &request.code_version),
            ("slurm_job", &request.slurm_job),
        ] {
            reported::check_name(field, value)?;
        }
        reported::check_count("kinds", request.kinds.len(), reported::MAX_KINDS)?;
        request.kinds.iter().try_for_each(|kind| reported::check_name("kinds", kind))?;
        let worker = WorkerInfo {
            name: request.name,
            host: request.host,
            slurm_job: Some(request.slurm_job).filter(|job| !job.is_empty()),
            cores: request.cores,
            code_version: request.code_version,
            kinds: request.kinds,
        };
        let worker_id = self.queue.register_worker(&worker).await.map_err(status)?;
        tracing::info!(worker = %worker_id, host = %worker.host, name = %worker.name, kinds = ?worker.kinds, "worker registered");
        let settings = self.queue.settings();
        Ok(Response::new(RegisterReply {
            worker_id,
            heartbeat_interval_ms: settings.heartbeat_interval.as_millis() as u32,
            lease_ms: settings.lease.as_millis() as u32,
        }))
    }

    async fn claim(&self, request: Request<ClaimRequest>) -> Result<Response<ClaimReply>, Status> {
        let request = request.into_inner();
        let wait = Duration::from_millis(u64::from(request.wait_ms)).min(MAX_CLAIM_WAIT);
        let offer = Offer { cpus: request.cpus.max(1), sweeps: request.sweep_ids };
        let lease = self.queue.claim(&request.worker_id, &offer, wait).await.map_err(status)?;
        Ok(Response::new(ClaimReply {
            lease: lease.map(|lease| Lease {
                run_id: lease.run_id,
                lease_token: lease.token,
                kind: lease.kind,
                config_json: lease.config,
                seed: lease.seed,
                attempt: lease.attempt,
                lease_expires_at_ms: lease.expires_at_ms,
            }),
        }))
    }

    async fn heartbeat(&self, request: Request<HeartbeatRequest>) -> Result<Response<HeartbeatReply>, Status> {
        let request = request.into_inner();
        let run = token(request.run)?;
        let phase = reported::check_phase(&request.phase)?;
        let (cancel, lease_expires_at_ms) =
            self.queue.heartbeat(run.run_id, &run.lease_token, phase, request.progress).await.map_err(status)?;
        Ok(Response::new(HeartbeatReply { cancel, lease_expires_at_ms }))
    }

    async fn report_metrics(
        &self,
        request: Request<ReportMetricsRequest>,
    ) -> Result<Response<ReportMetricsReply>, Status> {
        let request = request.into_inner();
        let run = token(request.run)?;
        reported::check_count("points", request.points.len(), reported::MAX_POINTS_PER_CALL)?;
        request.points.iter().try_for_each(|point| reported::check_name("points.name", &point.name))?;
        let points: Vec<(u64, String, f64)> =
            request.points.into_iter().map(|point| (point.step, point.name, point.value)).collect();
        if let Some((_, name, _)) = points.iter().find(|(_, name, value)| name.is_empty() || !value.is_finite()) {
            return Err(Status::invalid_argument(format!(
                "metric `{name}`: names must be non-empty and values finite"
            )));
        }
        let stored = self.queue.report_metrics(run.run_id, &run.lease_token, &points).await.map_err(status)?;
        Ok(Response::new(ReportMetricsReply { stored: stored as u32 }))
    }

    async fn put_artifact(
        &self,
        request: Request<Streaming<ArtifactChunk>>,
    ) -> Result<Response<PutArtifactReply>, Status> {
        let mut stream = request.into_inner();
        let first = stream.message().await?.ok_or_else(|| Status::invalid_argument("empty artifact stream"))?;
        let run = token(first.run)?;
        if first.name.is_empty() {
            return Err(Status::invalid_argument("the first chunk must name the artifact"));
        }
        reported::check_name("name", &first.name)?;
        // Before reading the rest: a caller without the lease never gets its bytes buffered.
        self.queue.check_upload(run.run_id, &run.lease_token, &first.name).await.map_err(status)?;
        let limit = self.queue.settings().max_artifact_bytes;
        let mut data = first.data;
        while let Some(chunk) = stream.message().await? {
            data.extend_from_slice(&chunk.data);
            if limit < data.len() {
                return Err(Status::invalid_argument(format!("artifact over the limit of {limit} bytes")));
            }
        }
        let sha256 = hex::encode(Sha256::digest(&data));
        if !first.sha256.is_empty() && first.sha256 != sha256 {
            return Err(Status::invalid_argument(format!("sha256 mismatch: sent {}, received {sha256}", first.sha256)));
        }
        let stored = self.queue.put_artifact(run.run_id, &run.lease_token, &first.name, &data).await.map_err(status)?;
        Ok(Response::new(PutArtifactReply { sha256: stored, size: data.len() as u64 }))
    }

    type GetArtifactStream = ChunkStream;

    async fn get_artifact(&self, request: Request<GetArtifactRequest>) -> Result<Response<ChunkStream>, Status> {
        let request = request.into_inner();
        let run = token(request.run)?;
        let owner = match request.from_run {
            0 => run.run_id,
            other => other,
        };
        let not_found = || Status::not_found(format!("artifact `{}` of run {owner}", request.name));
        let (sha256, data) = if request.sha256_only {
            let sha256 = self.queue.leased_artifact_sha256(run.run_id, &run.lease_token, owner, &request.name).await;
            (sha256.map_err(status)?.ok_or_else(not_found)?, Vec::new())
        } else {
            let artifact = self.queue.get_leased_artifact(run.run_id, &run.lease_token, owner, &request.name).await;
            let artifact = artifact.map_err(status)?.ok_or_else(not_found)?;
            (artifact.sha256, artifact.data)
        };
        let chunks: Vec<Vec<u8>> = match data.is_empty() {
            true => vec![Vec::new()],
            false => data.chunks(relnav_proto::ARTIFACT_CHUNK_BYTES).map(<[u8]>::to_vec).collect(),
        };
        let name = request.name;
        let stream = futures::stream::iter(chunks.into_iter().enumerate().map(move |(index, data)| {
            Ok(ArtifactChunk {
                run: None,
                name: if index == 0 { name.clone() } else { String::new() },
                sha256: if index == 0 { sha256.clone() } else { String::new() },
                data,
            })
        }));
        Ok(Response::new(stream.boxed()))
    }

    async fn complete(&self, request: Request<CompleteRequest>) -> Result<Response<CompleteReply>, Status> {
        let request = request.into_inner();
        let run = token(request.run)?;
        let output: JobOutput = serde_json::from_str(&request.result_json)
            .map_err(|err| Status::invalid_argument(format!("result_json: {err}")))?;
        reported::check_result(&output)?;
        let recorded = self.queue.complete(run.run_id, &run.lease_token, &output).await.map_err(status)?;
        Ok(Response::new(CompleteReply { recorded }))
    }

    async fn fail(&self, request: Request<FailRequest>) -> Result<Response<FailReply>, Status> {
        let request = request.into_inner();
        let run = token(request.run)?;
        let error = reported::cut_error(request.error);
        let failure = Failure { error, retryable: request.retryable, cancelled: request.cancelled };
        let outcome = self.queue.fail(run.run_id, &run.lease_token, &failure).await.map_err(status)?;
        Ok(Response::new(FailReply { status: outcome.status.to_string() }))
    }

    async fn release(&self, request: Request<ReleaseRequest>) -> Result<Response<ReleaseReply>, Status> {
        let run = token(request.into_inner().run)?;
        self.queue.release(run.run_id, &run.lease_token).await.map_err(status)?;
        Ok(Response::new(ReleaseReply {}))
    }
}
