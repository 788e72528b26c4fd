//! `/patients/{id}/reports/drift`: whether the patient's choices changed recently (issue 16), in
//! words for everyone who reads the care report and with the evidence for therapists. A thin
//! adapter over [`crate::service::drift`].
use axum::Router;
use axum::routing::get;
use serde::Serialize;

use super::StaffPatient;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::reports::drift::DriftFlag;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route(
        "/api/v1/patients/{patient_id}/reports/drift",
        get(get_drift),
    )
}

/// The current model's drift flag; `drift: null` when there is nothing to tell this reader (no
/// model, a version from before drift checks, or no change for a caregiver).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct DriftView {
    pub drift: Option<DriftFlag>,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/drift", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = DriftView), (status = 404)))]
pub async fn get_drift(mut p: StaffPatient) -> Result<ApiJson<DriftView>> {
    Ok(ApiJson(DriftView {
        drift: crate::service::drift::current(&mut p.conn, &p.guard).await?,
    }))
}
