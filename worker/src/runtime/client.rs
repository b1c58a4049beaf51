//! The gRPC client a worker uses: a lazily connected channel with the bearer
//! token attached to every call and explicit message limits.
//!
//! Lazy connection lets a worker start before its coordinator and survive restarts.

use std::str::FromStr;

use anyhow::Context as _;
use relnav_proto::v1::coordinator_client;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Channel, Endpoint};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

/// Adds `authorization: Bearer TOKEN` to each request when auth is on.
#[derive(Debug, Clone)]
pub struct ClientAuth(Option<MetadataValue<Ascii>>);

impl ClientAuth {
    /// Sends `Bearer TOKEN` with every call, or nothing for `None`.
    pub fn bearer(token: Option<&str>) -> anyhow::Result<Self> {
        let header = match token {
            Some("") => anyhow::bail!("the token must not be empty"),
            Some(token) => Some(MetadataValue::try_from(format!("Bearer {token}"))),
            None => None,
        };
        Ok(Self(header.transpose().context("the token must be printable ASCII")?))
    }

    /// Sends no token.
    pub fn anonymous() -> Self {
        Self(None)
    }
}

impl Interceptor for ClientAuth {
    fn call(&mut self, mut request: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(value) = &self.0 {
            request.metadata_mut().insert("authorization", value.clone());
        }
        Ok(request)
    }
}

/// The coordinator client type.
pub type CoordinatorClient = coordinator_client::CoordinatorClient<InterceptedService<Channel, ClientAuth>>;

/// A client for the coordinator at `url` (connects on first use).
pub fn connect(url: &str, auth: &ClientAuth, max_message_bytes: usize) -> anyhow::Result<CoordinatorClient> {
    let (channel, interceptor) = lazy_channel(url, auth)?;
    Ok(coordinator_client::CoordinatorClient::with_interceptor(channel, interceptor)
        .max_decoding_message_size(max_message_bytes)
        .max_encoding_message_size(max_message_bytes))
}

/// Checks that a coordinator answers at `url` and accepts `auth`: its gRPC health
/// service reports the `Coordinator` service as serving, within 5 s.
pub async fn check_serving(url: &str, auth: &ClientAuth) -> anyhow::Result<()> {
    let (channel, interceptor) = lazy_channel(url, auth)?;
    let mut health = HealthClient::with_interceptor(channel, interceptor);
    let request = HealthCheckRequest { service: "relnav.v1.Coordinator".into() };
    let reply = tokio::time::timeout(std::time::Duration::from_secs(5), health.check(request))
        .await
        .map_err(|_| anyhow::anyhow!("the coordinator at {url} does not answer within 5 s"))?
        .map_err(|status| anyhow::anyhow!("the coordinator at {url} does not answer: {}", status.message()))?;
    let serving = reply.into_inner().status == ServingStatus::Serving as i32;
    anyhow::ensure!(serving, "the coordinator at {url} is not serving");
    Ok(())
}

fn lazy_channel(url: &str, auth: &ClientAuth) -> anyhow::Result<(Channel, ClientAuth)> {
    let endpoint = Endpoint::from_str(url)
        .with_context(|| format!("bad coordinator URL `{url}`"))?
        .connect_timeout(std::time::Duration::from_secs(5))
        .tcp_nodelay(true);
    Ok((endpoint.connect_lazy(), auth.clone()))
}
