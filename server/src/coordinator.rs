//! Starting a coordinator: open and migrate the database, reap leases that
//! expired while it was down, then serve REST and gRPC until told to stop.
//!
//! `start` returns the bound addresses, so tests and `quickstart` can bind port 0.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use relnav_proto::v1::coordinator_server::CoordinatorServer;
use relnav_proto::v1::predictor_server::PredictorServer;
use relnav_worker::job::Registry;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinSet;
use tonic::service::interceptor::InterceptedService;

use crate::auth::Auth;
use crate::db::Db;
use crate::grpc::{CoordinatorService, interceptor};
use crate::http::{AppState, app};
use crate::listen::{self, ConnectionLimits};
use crate::predictor::PredictService;
use crate::queue::{Queue, QueueSettings};

/// Everything a coordinator needs to start.
pub struct CoordinatorConfig {
    /// The SQLite file.
    pub db_path: PathBuf,
    /// Where REST listens.
    pub rest_addr: SocketAddr,
    /// Where gRPC listens.
    pub grpc_addr: SocketAddr,
    /// The bearer token, if any.
    pub auth: Auth,
    /// Queue behaviour.
    pub queue: QueueSettings,
    /// The job kinds sweeps may use.
    pub registry: Registry,
    /// The largest REST request body.
    pub max_body_bytes: usize,
    /// The largest gRPC message either way.
    pub max_grpc_message_bytes: usize,
    /// How often expired leases are reaped.
    pub reap_interval: Duration,
    /// Predictions that may run at once (each on a blocking thread).
    pub inference_threads: usize,
    /// What each listener allows its connections.
    pub connections: ConnectionLimits,
}

/// A coordinator that is serving.
pub struct RunningCoordinator {
    /// The bound REST address.
    pub rest_addr: SocketAddr,
    /// The bound gRPC address.
    pub grpc_addr: SocketAddr,
    queue: Queue,
    stop: watch::Sender<bool>,
    tasks: JoinSet<anyhow::Result<()>>,
}

impl RunningCoordinator {
    /// The queue it serves.
    pub fn queue(&self) -> &Queue {
        &self.queue
    }

    /// The REST base URL.
    pub fn rest_url(&self) -> String {
        format!("http://{}", self.rest_addr)
    }

    /// The gRPC URL workers connect to.
    pub fn grpc_url(&self) -> String {
        format!("http://{}", self.grpc_addr)
    }

    /// Stops serving (in-flight requests finish) and waits for every task.
    pub async fn shutdown(mut self) -> anyhow::Result<()> {
        let _ = self.stop.send(true);
        while let Some(joined) = self.tasks.join_next().await {
            joined.context("coordinator task panicked")??;
        }
        Ok(())
    }

    /// Serves until a task fails (it never ends on its own otherwise).
    pub async fn wait(mut self) -> anyhow::Result<()> {
        match self.tasks.join_next().await {
            Some(joined) => joined.context("coordinator task panicked")?,
            None => Ok(()),
        }
    }
}

/// Opens the database, reaps expired leases and starts serving.
pub async fn start(config: CoordinatorConfig) -> anyhow::Result<RunningCoordinator> {
    config.auth.check_bind(config.rest_addr)?;
    config.auth.check_bind(config.grpc_addr)?;
    let db = Db::open(&config.db_path).await.with_context(|| format!("opening {}", config.db_path.display()))?;
    let queue = Queue::new(db, config.queue, config.registry);
    let reaped = queue.reap().await.context("reaping expired leases at start-up")?;
    if 0 < reaped {
        tracing::info!("requeued {reaped} runs whose lease expired while the coordinator was down");
    }

    let rest = TcpListener::bind(config.rest_addr).await.with_context(|| format!("binding {}", config.rest_addr))?;
    let grpc = TcpListener::bind(config.grpc_addr).await.with_context(|| format!("binding {}", config.grpc_addr))?;
    let rest_addr = rest.local_addr()?;
    let grpc_addr = grpc.local_addr()?;
    let (stop, stopped) = watch::channel(false);
    let mut tasks = JoinSet::new();

    // One prediction service for gRPC and REST (`GET /v1/models`): one model cache,
    // one bound on inference, the same listing.
    let predictor_service =
        Arc::new(PredictService::new(queue.clone(), config.inference_threads, config.max_grpc_message_bytes));
    let state = AppState::with_predictor(queue.clone(), config.auth.clone(), predictor_service.clone());
    let router = app(state, config.max_body_bytes);
    let (rest_stop, limits) = (stopped.clone(), config.connections);
    tasks.spawn(async move { listen::serve_rest(rest, router, limits, rest_stop).await.context("serving REST") });

    let (health, health_service) = tonic_health::server::health_reporter();
    health.set_serving::<CoordinatorServer<CoordinatorService>>().await;
    health.set_serving::<PredictorServer<PredictService>>().await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(relnav_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()
        .context("building gRPC reflection")?;
    let predictor = PredictorServer::from_arc(predictor_service)
        .max_decoding_message_size(config.max_grpc_message_bytes)
        .max_encoding_message_size(config.max_grpc_message_bytes);
    let coordinator = CoordinatorServer::new(CoordinatorService::new(queue.clone()))
        .max_decoding_message_size(config.max_grpc_message_bytes)
        .max_encoding_message_size(config.max_grpc_message_bytes);
    let check = interceptor(config.auth.clone());
    let mut grpc_stop = stopped.clone();
    tasks.spawn(async move {
        tonic::transport::Server::builder()
            .http2_keepalive_interval(Some(limits.keepalive))
            .http2_keepalive_timeout(Some(limits.keepalive))
            .add_service(InterceptedService::new(coordinator, check.clone()))
            .add_service(InterceptedService::new(predictor, check.clone()))
            .add_service(InterceptedService::new(reflection, check.clone()))
            .add_service(InterceptedService::new(health_service, check))
            .serve_with_incoming_shutdown(listen::grpc_incoming(grpc, limits), async move {
                let _ = grpc_stop.wait_for(|&stop| stop).await;
            })
            .await
            .context("serving gRPC")
    });

    let reaper = queue.clone();
    let mut reaper_stop = stopped;
    let interval = config.reap_interval;
    tasks.spawn(async move {
        loop {
            tokio::select! {
                _ = reaper_stop.wait_for(|&stop| stop) => return Ok(()),
                () = tokio::time::sleep(interval) => {}
            }
            match reaper.reap().await {
                Ok(0) => {}
                Ok(reaped) => tracing::info!("requeued {reaped} runs whose lease expired"),
                Err(err) => tracing::error!("reaping leases: {err}"),
            }
        }
    });

    Ok(RunningCoordinator { rest_addr, grpc_addr, queue, stop, tasks })
}
