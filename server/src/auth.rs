//! Bearer-token authentication for every REST and gRPC call, and the rule that a
//! coordinator bound beyond loopback must have a token.
//!
//! Tokens are compared in constant time, so response timing leaks nothing.

use std::net::SocketAddr;
use std::sync::Arc;

use subtle::ConstantTimeEq;

/// The token callers must present, if auth is on (cheap to clone).
#[derive(Debug, Clone, Default)]
pub struct Auth {
    token: Option<Arc<str>>,
}

/// Why a start-up or a request was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// No `Authorization` header or metadata.
    #[error("missing bearer token")]
    Missing,
    /// A token that is not the configured one.
    #[error("wrong bearer token")]
    Wrong,
    /// Binding a non-loopback address with no token configured.
    #[error("refusing to listen on {0} without a token: pass --token or set RELNAV_TOKEN, or bind 127.0.0.1")]
    OpenBind(SocketAddr),
    /// An empty token.
    #[error("the token must not be empty")]
    EmptyToken,
}

impl Auth {
    /// Auth with `token`, or no auth for `None`.
    pub fn new(token: Option<String>) -> Result<Self, AuthError> {
        match token {
            Some(token) if token.is_empty() => Err(AuthError::EmptyToken),
            token => Ok(Self { token: token.map(Arc::from) }),
        }
    }

    /// Whether a token is required.
    pub fn is_enabled(&self) -> bool {
        self.token.is_some()
    }

    /// Refuses to serve `addr` beyond loopback without a token.
    pub fn check_bind(&self, addr: SocketAddr) -> Result<(), AuthError> {
        match self.token.is_none() && !addr.ip().is_loopback() {
            true => Err(AuthError::OpenBind(addr)),
            false => Ok(()),
        }
    }

    /// Checks an `Authorization` header value (`Bearer TOKEN`).
    pub fn check_header(&self, header: Option<&[u8]>) -> Result<(), AuthError> {
        let Some(expected) = &self.token else { return Ok(()) };
        let presented = header.and_then(|value| value.strip_prefix(b"Bearer ")).ok_or(AuthError::Missing)?;
        match bool::from(presented.ct_eq(expected.as_bytes())) {
            true => Ok(()),
            false => Err(AuthError::Wrong),
        }
    }

    /// The client side: the token each gRPC call of a worker or client carries.
    pub fn client(&self) -> anyhow::Result<relnav_worker::runtime::ClientAuth> {
        relnav_worker::runtime::ClientAuth::bearer(self.token.as_deref())
    }

    /// The header value a client sends, if auth is on.
    pub fn header_value(&self) -> Option<String> {
        self.token.as_ref().map(|token| format!("Bearer {token}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_checked_when_configured() {
        let auth = Auth::new(Some("s3cret".into())).unwrap();
        assert_eq!(auth.check_header(Some(b"Bearer s3cret")), Ok(()));
        assert_eq!(auth.check_header(Some(b"Bearer s3cre")), Err(AuthError::Wrong));
        assert_eq!(auth.check_header(Some(b"s3cret")), Err(AuthError::Missing));
        assert_eq!(auth.check_header(None), Err(AuthError::Missing));
        assert_eq!(Auth::default().check_header(None), Ok(()));
    }

    #[test]
    fn open_binds_need_a_token() {
        let open: SocketAddr = "0.0.0.0:8080".parse().unwrap();
        let local: SocketAddr = "127.0.0.1:8080".parse().unwrap();
        assert_eq!(Auth::default().check_bind(open), Err(AuthError::OpenBind(open)));
        assert_eq!(Auth::default().check_bind(local), Ok(()));
        assert_eq!(Auth::new(Some("t".into())).unwrap().check_bind(open), Ok(()));
        assert_eq!(Auth::new(Some(String::new())).unwrap_err(), AuthError::EmptyToken);
    }
}
