//! `GET /patients/{id}/adherence?days=N`: planned and done sessions per day of the patient's
//! calendar, by the goal versions in force on each day. A thin adapter over
//! [`crate::service::adherence`].
use axum::Router;
use axum::extract::Query;
use axum::routing::get;
use serde::Deserialize;

use super::StaffPatient;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::reports::adherence::Adherence;
use crate::service::adherence as service;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route(
        "/api/v1/patients/{patient_id}/adherence",
        get(get_adherence),
    )
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct AdherenceQuery {
    /// Days ending today (1-366, default 14).
    #[serde(default)]
    pub days: Option<u32>,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/adherence", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path), AdherenceQuery),
    responses((status = 200, body = Adherence), (status = 403), (status = 404), (status = 422)))]
pub async fn get_adherence(
    mut p: StaffPatient,
    Query(q): Query<AdherenceQuery>,
) -> Result<ApiJson<Adherence>> {
    let days = q.days.unwrap_or(14);
    let now = time::OffsetDateTime::now_utc();
    Ok(ApiJson(
        service::days(&mut p.conn, &p.guard, days, now).await?,
    ))
}
