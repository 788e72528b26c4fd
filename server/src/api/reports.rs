//! `/patients/{id}/reports/*`: preference, motivation, capability and model-quality reports
//! (SPEC §6), for the patient's therapists and caregivers. Thin adapters over
//! [`crate::service::reports`].
use axum::Router;
use axum::routing::get;

use super::StaffPatient;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::reports::capability::CapabilityReport;
use crate::service::reports::{self as service, MotivationView, PreferencesView, QualityView};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/patients/{patient_id}/reports/preferences",
            get(get_preferences),
        )
        .route(
            "/api/v1/patients/{patient_id}/reports/motivation",
            get(get_motivation),
        )
        .route(
            "/api/v1/patients/{patient_id}/reports/capability",
            get(get_capability),
        )
        .route(
            "/api/v1/patients/{patient_id}/reports/quality",
            get(get_quality),
        )
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/preferences", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = PreferencesView), (status = 404)))]
pub async fn get_preferences(mut p: StaffPatient) -> Result<ApiJson<PreferencesView>> {
    Ok(ApiJson(service::preferences(&mut p.conn, &p.guard).await?))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/motivation", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = MotivationView), (status = 404)))]
pub async fn get_motivation(mut p: StaffPatient) -> Result<ApiJson<MotivationView>> {
    Ok(ApiJson(service::motivation(&mut p.conn, &p.guard).await?))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/capability", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = Object), (status = 404)))]
pub async fn get_capability(mut p: StaffPatient) -> Result<ApiJson<CapabilityReport>> {
    Ok(ApiJson(service::capability(&mut p.conn, &p.guard).await?))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/quality", tag = "reports", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = QualityView), (status = 404)))]
pub async fn get_quality(mut p: StaffPatient) -> Result<ApiJson<QualityView>> {
    Ok(ApiJson(service::quality(&mut p.conn, &p.guard).await?))
}
