//! `GET /patients/{id}/plan`: what the patient's robots are served now, and which plan version
//! each robot last fetched (staff view). A thin adapter over [`crate::service::plan`].
use axum::Router;
use axum::routing::get;

use super::StaffPatient;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::plan::{self as service, PatientPlan};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/patients/{patient_id}/plan", get(get_patient_plan))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/plan", tag = "plan", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = PatientPlan), (status = 403), (status = 404)))]
pub async fn get_patient_plan(mut p: StaffPatient) -> Result<ApiJson<PatientPlan>> {
    Ok(ApiJson(service::for_staff(&mut p.conn, &p.guard).await?))
}
