//! `/patients/{patient_id}/sessions`: uploaded session logs, for the patient's linked staff, as
//! JSON (the default) or, with `Accept: text/csv`, as a spreadsheet download with one row per
//! activity. Thin adapters over [`crate::service::sessions`].
use axum::Router;
use axum::extract::Query;
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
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
        .route("/api/v1/patients/{patient_id}/sessions", get(list_sessions))
        .route(
            "/api/v1/patients/{patient_id}/sessions/{session_id}",
            get(get_session),
        )
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct ListQuery {
    /// At most this many, newest first (default 100, max 1000; JSON only: the CSV holds every
    /// session).
    #[serde(default)]
    pub limit: Option<i64>,
}

/// A CSV body as a download named `filename`, never cached (it is health data).
pub fn csv_attachment(filename: &str, body: String) -> Response {
    let disposition = HeaderValue::from_str(&format!("attachment; filename=\"{filename}\""))
        .unwrap_or(HeaderValue::from_static("attachment"));
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static("text/csv; charset=utf-8"),
            ),
            (header::CONTENT_DISPOSITION, disposition),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
        ],
        body,
    )
        .into_response()
}

/// The file name of a patient's sessions export.
pub fn export_filename(patient: PatientId) -> String {
    format!("sessions-{patient}.csv")
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions", tag = "sessions", params(("patient_id" = crate::domain::PatientId, Path), ListQuery),
    responses((status = 200, description = "JSON by default: session headers, newest first. With `Accept: text/csv`: every session as a download (`Content-Disposition: attachment`), one row per activity, oldest first, with a header row: session_id, started_local (patient's zone), started_utc, goal_id, goal, goal_version, option_id, option_title, group, variant, standing, minutes, advised, end_reason (words), end_reason_code; a session without activities is one row with the activity columns empty.",
        content((Vec<SessionSummary> = "application/json"), (String = "text/csv"))),
        (status = 403), (status = 404)))]
pub async fn list_sessions(
    mut p: StaffPatient,
    headers: HeaderMap,
    Query(q): Query<ListQuery>,
) -> Result<Response> {
    if super::negotiate::prefers(&headers, &["text/csv"]) {
        let body = service::export_csv(&mut p.conn, &p.guard).await?;
        return Ok(csv_attachment(&export_filename(p.guard.patient_id()), body));
    }
    Ok(ApiJson(service::list(&mut p.conn, &p.guard, q.limit).await?).into_response())
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/sessions/{session_id}", tag = "sessions", params(("patient_id" = crate::domain::PatientId, Path), ("session_id" = crate::domain::SessionId, Path)),
    responses((status = 200, description = "{log, robot_id, advice_set, received_at}"), (status = 403), (status = 404)))]
pub async fn get_session(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, SessionId)>,
) -> Result<ApiJson<SessionView>> {
    Ok(ApiJson(service::get(&mut p.conn, &p.guard, path.1).await?))
}
