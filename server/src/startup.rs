//! Building the application (database, state, router, listener) and serving it.
//!
//! The accept loop is our own (hyper's HTTP/1 connection over axum's router) rather than
//! `axum::serve`, which takes no settings: at most `max_connections` connections are served at
//! once (the rest wait in the kernel's listen backlog, so a flood of half-open sockets cannot use
//! up the process's file descriptors), and a client that does not send a request's headers within
//! `header_timeout_s` — a partial header, or nothing on a kept-alive connection — is disconnected,
//! as is one that moves no byte either way for `idle_timeout_s` (a client that stops reading).
use std::net::SocketAddr;
use std::pin::pin;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use axum::Router;
use axum::extract::ConnectInfo;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Semaphore, watch};
use tower::ServiceExt;

use crate::config::Config;
use crate::ops::idle_timeout::IdleTimeout;
use crate::state::AppState;
use crate::{db, routes};

/// A bound, migrated, ready-to-serve server.
pub struct Application {
    listener: TcpListener,
    port: u16,
    state: AppState,
}

impl Application {
    /// Opens and migrates the database and binds the listener (port 0 picks a free port).
    pub async fn build(config: Config) -> anyhow::Result<Application> {
        anyhow::ensure!(
            config.max_connections > 0,
            "--max-connections must be at least 1"
        );
        anyhow::ensure!(
            config.header_timeout_s > 0,
            "--header-timeout-s must be at least 1"
        );
        warn_if_near_file_limit(config.max_connections);
        let pool = db::connect(&config.db).await?;
        let listener = TcpListener::bind(config.listen)
            .await
            .with_context(|| format!("binding {}", config.listen))?;
        let port = listener.local_addr()?.port();
        let workers = config.worker_count();
        let job_settings = crate::inference::JobSettings::from_config(&config);
        let state = AppState::new(config, pool);
        crate::inference::start(state.db.clone(), state.jobs.clone(), job_settings, workers)
            .await?;
        Ok(Application {
            listener,
            port,
            state,
        })
    }

    /// The port actually bound.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// The state the server will run with (its database pool, config, …).
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Serves until Ctrl-C or SIGTERM, finishing requests in flight.
    pub async fn run_until_stopped(self) -> anyhow::Result<()> {
        self.run_until(shutdown_signal()).await
    }

    /// Serves until `shutdown` completes.
    pub async fn run_until(
        self,
        shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let app = routes::app(self.state.clone());
        let limits = ConnectionLimits {
            slots: Arc::new(Semaphore::new(self.state.config.max_connections)),
            header_timeout: Duration::from_secs(self.state.config.header_timeout_s),
            idle_timeout: Duration::from_secs(self.state.config.idle_timeout_s),
        };
        serve(self.listener, app, limits, shutdown).await;
        self.state.db.close().await;
        Ok(())
    }
}

struct ConnectionLimits {
    slots: Arc<Semaphore>,
    header_timeout: Duration,
    idle_timeout: Duration,
}

/// Accepts while a connection slot is free, until `shutdown`; then lets every open connection
/// finish its request in flight (idle ones close at once) and returns when all are closed.
async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) {
    // Dropped at shutdown, which tells every connection task to shut down gracefully; each task
    // holds a `closed_rx`, so `closed_tx.closed()` completes when the last one has ended.
    let (stop_tx, stop_rx) = watch::channel(());
    let (closed_tx, closed_rx) = watch::channel(());
    let mut shutdown = pin!(shutdown);
    loop {
        let accepted = tokio::select! {
            () = &mut shutdown => break,
            accepted = accept(&listener, &limits.slots) => accepted,
        };
        let Some((stream, peer, slot)) = accepted else {
            continue;
        };
        let app = app.clone();
        let mut stop_rx = stop_rx.clone();
        let closed_rx = closed_rx.clone();
        let header_timeout = limits.header_timeout;
        let io = TokioIo::new(IdleTimeout::new(stream, limits.idle_timeout));
        tokio::spawn(async move {
            let service = TowerToHyperService::new(app.map_request(
                move |req: axum::http::Request<hyper::body::Incoming>| {
                    let mut req = req.map(axum::body::Body::new);
                    req.extensions_mut().insert(ConnectInfo(peer));
                    req
                },
            ));
            let conn = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout)
                // Above the router's own limits, which answer in the error shape.
                .max_headers(2 * crate::routes::MAX_HEADERS)
                .serve_connection(io, service);
            let mut conn = pin!(conn);
            tokio::select! {
                result = conn.as_mut() => log_connection_end(result),
                _ = stop_rx.changed() => {
                    conn.as_mut().graceful_shutdown();
                    log_connection_end(conn.await);
                }
            }
            drop(slot);
            drop(closed_rx);
        });
    }
    drop(listener);
    drop(stop_tx);
    drop(closed_rx);
    closed_tx.closed().await;
}

/// Waits for a free slot, then for a connection. `None` after an accept error (its slot freed),
/// having paused a moment unless the client merely went away (so that running out of file
/// descriptors does not spin the loop).
async fn accept(
    listener: &TcpListener,
    slots: &Arc<Semaphore>,
) -> Option<(TcpStream, SocketAddr, tokio::sync::OwnedSemaphorePermit)> {
    let slot = slots.clone().acquire_owned().await.expect("never closed");
    match listener.accept().await {
        Ok((stream, peer)) => {
            // Responses are written whole; don't hold small ones back (Nagle).
            let _ = stream.set_nodelay(true);
            Some((stream, peer, slot))
        }
        Err(e) => {
            tracing::warn!(error = %e, "accepting a connection failed");
            if !matches!(
                e.kind(),
                std::io::ErrorKind::ConnectionAborted | std::io::ErrorKind::ConnectionReset
            ) {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            None
        }
    }
}

fn log_connection_end(result: Result<(), hyper::Error>) {
    if let Err(e) = result {
        // Timeouts and clients going away are routine; nothing for the operator.
        tracing::debug!(error = %e, "connection ended");
    }
}

/// Warns when the open-files limit leaves little room beyond `max_connections` (Linux only).
fn warn_if_near_file_limit(max_connections: usize) {
    let Ok(limits) = std::fs::read_to_string("/proc/self/limits") else {
        return;
    };
    let soft = limits
        .lines()
        .find(|l| l.starts_with("Max open files"))
        .and_then(|l| l.split_whitespace().nth(3))
        .and_then(|v| v.parse::<usize>().ok());
    if let Some(soft) = soft
        && soft < max_connections.saturating_add(128)
    {
        tracing::warn!(
            open_files_limit = soft,
            max_connections,
            "the open-files limit leaves under 128 descriptors beyond --max-connections; \
             lower --max-connections or raise `ulimit -n`"
        );
    }
}

/// Ctrl-C or SIGTERM (also how `server worker` is stopped).
pub(crate) async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
    tracing::info!("shutting down");
}
