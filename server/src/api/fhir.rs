//! `GET /patients/{id}/fhir`: the patient's clinical record as a FHIR R4 `Bundle` (type
//! `collection`, `application/fhir+json`), for the patient's therapists. A thin adapter over
//! [`crate::service::export::fhir_bundle`].
use axum::Router;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use super::StaffPatient;
use crate::error::Result;
use crate::service::export;
use crate::state::AppState;

/// The FHIR JSON media type (R4 and later).
pub const FHIR_JSON: &str = "application/fhir+json";

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/patients/{patient_id}/fhir", get(get_patient_fhir))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/fhir", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)),
    responses(
        (status = 200, content_type = "application/fhir+json", body = Object, description = "a FHIR R4 Bundle (collection): Patient, a Goal per goal, a CarePlan, an Observation per session and one for the current model"),
        (status = 401), (status = 403, description = "not the patient's therapist"), (status = 404)))]
pub async fn get_patient_fhir(mut p: StaffPatient) -> Result<Response> {
    let bundle = export::fhir_bundle(&mut p.conn, &p.guard).await?;
    let body = serde_json::to_vec(&bundle).map_err(anyhow::Error::from)?;
    Ok((
        [(header::CONTENT_TYPE, HeaderValue::from_static(FHIR_JSON))],
        body,
    )
        .into_response())
}
