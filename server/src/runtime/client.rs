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

use crate::auth::Auth;

/// Adds `authorization: Bearer TOKEN` to each request when auth is on.
#[derive(Debug, Clone)]
pub struct ClientAuth(Option<MetadataValue<Ascii>>);

impl ClientAuth {
    /// Sends `header` (`Bearer TOKEN`) with every call, or nothing for `None`.
    pub fn new(header: Option<MetadataValue<Ascii>>) -> Self {
        Self(header)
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
pub fn connect(url: &str, auth: &Auth, max_message_bytes: usize) -> anyhow::Result<CoordinatorClient> {
    let endpoint = Endpoint::from_str(url)
        .with_context(|| format!("bad coordinator URL `{url}`"))?
        .connect_timeout(std::time::Duration::from_secs(5))
        .tcp_nodelay(true);
    let header = auth
        .header_value()
        .map(|value| MetadataValue::try_from(value.as_str()))
        .transpose()
        .context("the token must be printable ASCII")?;
    let channel = endpoint.connect_lazy();
    Ok(coordinator_client::CoordinatorClient::with_interceptor(channel, ClientAuth(header))
        .max_decoding_message_size(max_message_bytes)
        .max_encoding_message_size(max_message_bytes))
}
