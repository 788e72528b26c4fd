//! Prometheus metrics at `GET /metrics`, rendered from the in-process recorder (no second
//! listener): request counts and latencies by route *template* (`MatchedPath`, never raw ids),
//! inference job durations, and — read from the database at scrape time — the job queue depth
//! and the robots online (seen in the last five minutes).
//!
//! Access: callers on the loopback address, or an admin's personal token. The server listens on
//! 127.0.0.1 by default, so a local Prometheus scrapes without credentials; a reverse proxy on
//! the same host must not forward `/metrics`.
use std::net::SocketAddr;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use axum::extract::{ConnectInfo, FromRequestParts, MatchedPath, Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use metrics_exporter_prometheus::{PrometheusBuilder, PrometheusHandle};

use crate::auth::Staff;
use crate::domain::Role;
use crate::error::ApiError;
use crate::state::AppState;

/// Latency buckets in seconds: 1 ms to 30 s (the request time limit).
const BUCKETS: &[f64] = &[
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0,
];
/// Inference jobs take seconds to minutes.
const JOB_BUCKETS: &[f64] = &[
    0.1, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0,
];

/// How recently a robot must have called to count as online.
const ONLINE_WINDOW: time::Duration = time::Duration::minutes(5);

/// The process-wide recorder's handle, installed on first use. (The `metrics` facade has one
/// global recorder; several in-process test servers share it.)
pub fn handle() -> &'static PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE.get_or_init(|| {
        let recorder = PrometheusBuilder::new()
            .set_buckets(BUCKETS)
            .and_then(|b| {
                b.set_buckets_for_metric(
                    metrics_exporter_prometheus::Matcher::Full(
                        "robota_inference_job_duration_seconds".into(),
                    ),
                    JOB_BUCKETS,
                )
            })
            .expect("bucket lists are non-empty")
            .build_recorder();
        let handle = recorder.handle();
        // Fails only if another recorder was installed first; then ours just stays empty.
        let _ = metrics::set_global_recorder(recorder);
        if let Ok(rt) = tokio::runtime::Handle::try_current() {
            let h = handle.clone();
            // Drains histogram samples into their buckets now and then, not only at scrape.
            rt.spawn(async move {
                loop {
                    tokio::time::sleep(Duration::from_secs(5)).await;
                    h.run_upkeep();
                }
            });
        }
        handle
    })
}

/// Route-layer middleware: counts and times every routed request by its route template.
pub async fn track(req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let method = req.method().as_str().to_string();
    let start = Instant::now();
    let response = next.run(req).await;
    let status = response.status().as_u16().to_string();
    let elapsed = start.elapsed().as_secs_f64();
    metrics::counter!("robota_http_requests_total",
        "method" => method.clone(), "route" => route.clone(), "status" => status)
    .increment(1);
    metrics::histogram!("robota_http_request_duration_seconds",
        "method" => method, "route" => route)
    .record(elapsed);
    response
}

/// Records a finished inference job (`outcome`: `current`, `kept_previous` or `failed`).
pub fn job_finished(outcome: &'static str, took: Duration) {
    metrics::histogram!("robota_inference_job_duration_seconds", "outcome" => outcome)
        .record(took.as_secs_f64());
    metrics::counter!("robota_inference_jobs_finished_total", "outcome" => outcome).increment(1);
}

/// `GET /metrics`: the Prometheus text format.
pub async fn get_metrics(
    State(state): State<AppState>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    req: Request,
) -> Response {
    if !peer.ip().is_loopback() {
        let (mut parts, _) = req.into_parts();
        match Staff::from_request_parts(&mut parts, &state).await {
            Ok(Staff(user)) if user.role() == Role::Admin => {}
            Ok(_) => return ApiError::forbidden("metrics are for admins").into_response(),
            Err(e) => return e.into_response(),
        }
    }
    if let Err(e) = refresh_gauges(&state).await {
        tracing::warn!(error = %e, "reading gauges for /metrics");
    }
    let h = handle();
    h.run_upkeep();
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        h.render(),
    )
        .into_response()
}

/// Gauges that are facts about the database rather than events: read them when scraped.
async fn refresh_gauges(state: &AppState) -> sqlx::Result<()> {
    let mut conn = state.db.acquire().await?;
    let jobs: Vec<(String, i64)> =
        sqlx::query_as("SELECT state, COUNT(*) FROM inference_jobs GROUP BY state")
            .fetch_all(&mut *conn)
            .await?;
    for s in ["queued", "running", "succeeded", "failed"] {
        let n = jobs.iter().find(|(k, _)| k == s).map_or(0, |(_, n)| *n);
        metrics::gauge!("robota_inference_jobs", "state" => s).set(n as f64);
    }
    let since = crate::db::timestamp(time::OffsetDateTime::now_utc() - ONLINE_WINDOW);
    let online: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM robots WHERE revoked_at IS NULL AND last_seen_at >= ?",
    )
    .bind(&since)
    .fetch_one(&mut *conn)
    .await?;
    metrics::gauge!("robota_robots_online").set(online as f64);
    let registered: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM robots WHERE revoked_at IS NULL")
            .fetch_one(&mut *conn)
            .await?;
    metrics::gauge!("robota_robots_registered").set(registered as f64);
    Ok(())
}
