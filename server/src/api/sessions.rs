//! `/patients/{patient_id}/sessions`: uploaded session logs, for the patient's linked staff.
//! Thin adapters over [`crate::service::sessions`].
use axum::Router;
use axum::extract::Query;
use axum::routing::get;
use serde::Deserialize;

use super::StaffPatient;
use crate::db::sessions::SessionSummary;
use crate::domain::{PatientId, SessionId};
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::sessions::{self as service, SessionView};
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

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions", tag = "sessions", params(("patient_id" = crate::domain::PatientId, Path), ListQuery),
    responses((status = 200, body = [SessionSummary]), (status = 403), (status = 404)))]
pub async fn list_sessions(
    mut p: StaffPatient,
    Query(q): Query<ListQuery>,
) -> Result<ApiJson<Vec<SessionSummary>>> {
    Ok(ApiJson(
        service::list(&mut p.conn, &p.guard, q.limit).await?,
    ))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions/{session_id}", tag = "sessions", params(("patient_id" = crate::domain::PatientId, Path), ("session_id" = crate::domain::SessionId, Path)),
    responses((status = 200, description = "{log, robot_id, advice_set, received_at}"), (status = 403), (status = 404)))]
pub async fn get_session(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, SessionId)>,
) -> Result<ApiJson<SessionView>> {
    Ok(ApiJson(service::get(&mut p.conn, &p.guard, path.1).await?))
}
