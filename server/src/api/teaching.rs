//! `GET /patients/{id}/next-advice`: which advice set's next session would teach the model
//! most. A thin adapter over [`crate::service::teaching`].
use axum::Router;
use axum::routing::get;

use super::StaffPatient;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::teaching::{self as service, NextAdviceView};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route(
        "/api/v1/patients/{patient_id}/next-advice",
        get(next_advice),
    )
}

/// The advice set to schedule next: for each advice set of the patient, the expected narrowing
/// of the current model's uncertainty (motivation per advice set, appeal of the targeted body
/// parts) from one more session under it, and the suggestion in words. Therapists only (a read
/// of the model's workings); `suggestion: null` before the first model or for a model stored
/// before these figures existed.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/next-advice", tag = "inference", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = NextAdviceView), (status = 403), (status = 404)))]
pub async fn next_advice(mut p: StaffPatient) -> Result<ApiJson<NextAdviceView>> {
    Ok(ApiJson(service::next_advice(&mut p.conn, &p.guard).await?))
}
