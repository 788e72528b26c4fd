//! `GET /healthz` (the process answers) and `GET /readyz` (the database answers and every
//! embedded migration is applied), for a supervisor or load balancer. Both are anonymous and
//! say nothing about the data.
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde_json::json;

use crate::state::AppState;

/// Liveness: answers as long as the process can serve a request at all.
pub async fn healthz() -> Response {
    Json(json!({ "status": "ok" })).into_response()
}

/// Readiness: 200 when the database is reachable and its schema is current, else 503.
pub async fn readyz(State(state): State<AppState>) -> Response {
    match check(&state).await {
        Ok(()) => Json(json!({ "status": "ready" })).into_response(),
        Err(reason) => {
            tracing::warn!(%reason, "not ready");
            (
                StatusCode::SERVICE_UNAVAILABLE,
                Json(json!({ "status": "not_ready", "reason": reason })),
            )
                .into_response()
        }
    }
}

async fn check(state: &AppState) -> Result<(), String> {
    let mut conn = state
        .db
        .acquire()
        .await
        .map_err(|_| "database unavailable".to_string())?;
    let applied = crate::db::stats::applied_migrations(&mut conn)
        .await
        .map_err(|_| "migrations table unreadable".to_string())?;
    let missing = sqlx::migrate!("../migrations")
        .iter()
        .filter(|m| !applied.contains(&m.version))
        .count();
    if missing > 0 {
        return Err(format!("{missing} migrations not applied"));
    }
    Ok(())
}
