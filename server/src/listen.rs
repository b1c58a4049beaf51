//! Connection guards of the coordinator's two listeners: a bound on open connections, a
//! deadline for a client's first request, HTTP/2 keepalive, and the open-files limit.
//!
//! A connection that never finishes its request must not hold a file descriptor for
//! good: REST (HTTP/1) closes a connection whose request head has not arrived within
//! `header_timeout` (hyper's header read timeout, also between keep-alive requests) and a
//! body that stalls as long (tower-http's body timeout); gRPC (HTTP/2) closes one that
//! has not sent the 24-byte connection preface within `header_timeout`, and after the
//! handshake one that stops answering keepalive pings. Past `max_connections` open
//! connections on a listener, a new one is closed as soon as it is accepted, so that
//! /healthz and the workers' calls keep a share of the process's descriptors.

use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, watch};
use tokio::time::Sleep;
use tokio_stream::Stream;
use tonic::transport::server::{Connected, TcpConnectInfo};

/// Bytes of the HTTP/2 client connection preface (RFC 9113, section 3.4).
const HTTP2_PREFACE_BYTES: usize = 24;

/// How long a stopping REST listener waits for its open requests.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(10);

/// What one listener allows its connections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectionLimits {
    /// Open connections at most; one more is closed when accepted (1,024).
    pub max_connections: usize,
    /// How long a client has to send a request head (REST) or the connection preface
    /// (gRPC), and the longest pause inside a REST body (10 s).
    pub header_timeout: Duration,
    /// Interval of the gRPC server's HTTP/2 keepalive pings, and how long it waits for
    /// each answer (20 s).
    pub keepalive: Duration,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self { max_connections: 1024, header_timeout: Duration::from_secs(10), keepalive: Duration::from_secs(20) }
    }
}

/// Raises the soft open-files limit to the hard one (often 1,024 by default, too few for
/// two listeners of 1,024 connections each); returns the limit now in force.
pub fn raise_open_files_limit() -> io::Result<u64> {
    let (_, hard) = rlimit::Resource::NOFILE.get()?;
    rlimit::increase_nofile_limit(hard)
}

/// Accepts connections while a permit of `limit` is free; others are closed at once.
async fn accept(listener: &TcpListener, limit: &Arc<Semaphore>) -> io::Result<(TcpStream, OwnedSemaphorePermit)> {
    loop {
        let (stream, peer) = listener.accept().await?;
        match limit.clone().try_acquire_owned() {
            Ok(permit) => return Ok((stream, permit)),
            Err(_) => tracing::warn!(%peer, "closing a new connection: the listener's connection limit is reached"),
        }
    }
}

/// Serves `router` on `listener` over HTTP/1 under `limits` until `stop` turns true, then
/// lets open requests finish for up to [`SHUTDOWN_WAIT`].
pub async fn serve_rest(
    listener: TcpListener,
    router: Router,
    limits: ConnectionLimits,
    mut stop: watch::Receiver<bool>,
) -> io::Result<()> {
    let limit = Arc::new(Semaphore::new(limits.max_connections));
    let graceful = GracefulShutdown::new();
    let router = router.layer(tower_http::timeout::RequestBodyTimeoutLayer::new(limits.header_timeout));
    loop {
        let accepted = tokio::select! {
            _ = stop.wait_for(|&stop| stop) => break,
            accepted = accept(&listener, &limit) => accepted,
        };
        let (stream, permit) = match accepted {
            Ok(accepted) => accepted,
            // A failed accept (EMFILE, say) ends no one else's connection; try again shortly.
            Err(err) => {
                tracing::warn!("accepting a REST connection: {err}");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        let mut http = hyper::server::conn::http1::Builder::new();
        http.timer(TokioTimer::new()).header_read_timeout(limits.header_timeout);
        let service = TowerToHyperService::new(router.clone());
        let connection = graceful.watch(http.serve_connection(TokioIo::new(stream), service));
        tokio::spawn(async move {
            // A client that closes, times out or sends garbage ends only its own connection.
            let _ = connection.await;
            drop(permit);
        });
    }
    if tokio::time::timeout(SHUTDOWN_WAIT, graceful.shutdown()).await.is_err() {
        tracing::warn!("REST requests still open after {SHUTDOWN_WAIT:?}; stopping anyway");
    }
    Ok(())
}

/// `listener`'s connections for tonic, each holding a permit of the listener's
/// connection bound and failing its reads if the HTTP/2 preface is late.
pub fn grpc_incoming(
    listener: TcpListener,
    limits: ConnectionLimits,
) -> impl Stream<Item = io::Result<Guarded>> + Send + 'static {
    let limit = Arc::new(Semaphore::new(limits.max_connections));
    futures::stream::unfold((listener, limit), move |(listener, limit)| async move {
        let accepted = accept(&listener, &limit).await;
        if accepted.is_err() {
            // tonic skips a failed accept (EMFILE, say) and asks again: not at once.
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let item = accepted.map(|(stream, permit)| Guarded::new(stream, permit, limits.header_timeout));
        Some((item, (listener, limit)))
    })
}

/// A gRPC connection: its stream, its permit, and the deadline of its preface.
pub struct Guarded {
    stream: TcpStream,
    _permit: OwnedSemaphorePermit,
    /// Running until the preface has arrived.
    preface: Option<(Pin<Box<Sleep>>, usize)>,
}

impl Guarded {
    fn new(stream: TcpStream, permit: OwnedSemaphorePermit, timeout: Duration) -> Self {
        Self { stream, _permit: permit, preface: Some((Box::pin(tokio::time::sleep(timeout)), 0)) }
    }
}

impl AsyncRead for Guarded {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let this = &mut *self;
        let read = Pin::new(&mut this.stream).poll_read(cx, buf);
        let Some((deadline, received)) = &mut this.preface else { return read };
        match read {
            Poll::Ready(Ok(())) => {
                *received += buf.filled().len() - before;
                if HTTP2_PREFACE_BYTES <= *received {
                    this.preface = None;
                }
                Poll::Ready(Ok(()))
            }
            Poll::Pending => match deadline.as_mut().poll(cx) {
                Poll::Ready(()) => {
                    Poll::Ready(Err(io::Error::new(io::ErrorKind::TimedOut, "no HTTP/2 preface in time")))
                }
                Poll::Pending => Poll::Pending,
            },
            failed => failed,
        }
    }
}

impl AsyncWrite for Guarded {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, data: &[u8]) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write(cx, data)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}

impl Connected for Guarded {
    type ConnectInfo = TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.stream.connect_info()
    }
}
