//! Prometheus metrics at `GET /metrics`, rendered from the in-process recorder
//! ([`super::recorder`]; no second listener), plus gauges read from the database at scrape
//! time: the job queue depth and the robots online (seen in the last five minutes).
//!
//! Access: callers on the loopback address, or an admin's personal token. The server listens on
//! 127.0.0.1 by default, so a local Prometheus scrapes without credentials; a reverse proxy on
//! the same host must not forward `/metrics`.
use std::net::SocketAddr;

use axum::extract::{ConnectInfo, FromRequestParts, Request, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::recorder::handle;
use crate::auth::Staff;
use crate::db;
use crate::domain::{JobState, Role};
use crate::error::ApiError;
use crate::state::AppState;

/// How recently a robot must have called to count as online.
const ONLINE_WINDOW: time::Duration = time::Duration::minutes(5);

/// `GET /metrics`: the Prometheus text format.
pub async fn get_metrics(
    State(state): State<AppState>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    req: Request,
) -> Response {
    if !peer.ip().is_loopback() {
        let (mut parts, _) = req.into_parts();
        match Staff::from_request_parts(&mut parts, &state).await {
            Ok(Staff(user)) if user.role == Role::Admin => {}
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
    let jobs = db::stats::jobs_by_state(&mut conn).await?;
    for s in [
        JobState::Queued,
        JobState::Running,
        JobState::Succeeded,
        JobState::Failed,
    ] {
        let n = jobs.iter().find(|(k, _)| *k == s).map_or(0, |(_, n)| *n);
        metrics::gauge!("robota_inference_jobs", "state" => s.as_str()).set(n as f64);
    }
    let since = time::OffsetDateTime::now_utc() - ONLINE_WINDOW;
    let online = db::stats::robots_seen_since(&mut conn, since).await?;
    metrics::gauge!("robota_robots_online").set(online as f64);
    let registered = db::stats::robots_registered(&mut conn).await?;
    metrics::gauge!("robota_robots_registered").set(registered as f64);
    Ok(())
}
