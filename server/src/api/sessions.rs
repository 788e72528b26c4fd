//! `/patients/{patient_id}/sessions`: uploaded session logs, for the patient's linked staff.
use axum::Router;
use axum::extract::{Path, Query, State};
use axum::routing::get;
use protocol::SessionLog;
use serde::{Deserialize, Serialize};

use crate::auth::Staff;
use crate::auth::access::{PatientAction, authorize_patient};
use crate::db;
use crate::db::audit::Actor;
use crate::db::sessions::SessionSummary;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{patient_id}/sessions", get(list_sessions))
        .route(
            "/patients/{patient_id}/sessions/{session_id}",
            get(get_session),
        )
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct ListQuery {
    /// At most this many, newest first (default 100, max 1000).
    #[serde(default)]
    pub limit: Option<i64>,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions", tag = "sessions", params(ListQuery),
    responses((status = 200, body = [SessionSummary]), (status = 403), (status = 404)))]
pub async fn list_sessions(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
    Query(q): Query<ListQuery>,
) -> Result<ApiJson<Vec<SessionSummary>>> {
    let limit = q.limit.unwrap_or(100).clamp(1, 1000);
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "list",
        Some(&patient_id),
        "session",
        None,
    )
    .await?;
    Ok(ApiJson(
        db::sessions::list_for_patient(&mut conn, &patient_id, limit).await?,
    ))
}

/// A stored session: the log as uploaded and what the server recorded about it.
#[derive(Debug, Serialize)]
pub struct SessionView {
    pub log: SessionLog,
    pub robot_id: String,
    pub advice_set: String,
    pub received_at: String,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions/{session_id}", tag = "sessions",
    responses((status = 200, description = "{log, robot_id, advice_set, received_at}"), (status = 403), (status = 404)))]
pub async fn get_session(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, session_id)): Path<(String, String)>,
) -> Result<ApiJson<SessionView>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    let stored = db::sessions::get(&mut conn, &session_id)
        .await?
        .filter(|s| s.patient_id == patient_id)
        .ok_or(ApiError::NotFound)?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&patient_id),
        "session",
        Some(&session_id),
    )
    .await?;
    Ok(ApiJson(SessionView {
        log: stored.log,
        robot_id: stored.robot_id,
        advice_set: stored.advice_set,
        received_at: stored.received_at,
    }))
}
