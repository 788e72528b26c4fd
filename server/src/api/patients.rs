//! `/patients`: patient records (create, read, update, archive; never deleted) and their links
//! to staff. Thin adapters over [`crate::service::patients`].
use axum::Router;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::routing::{delete, get, post};
use serde::Deserialize;

use super::StaffPatient;
use crate::auth::Staff;
use crate::db::patients::{LinkedStaff, Patient};
use crate::domain::{PatientId, UserId};
use crate::error::{ApiError, Result};
use crate::extract::{ApiJson, ApiPath};
use crate::service::audit::AuditEntry;
use crate::service::patients::{self as service, CreatePatient, UpdatePatient};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/patients", get(list_patients).post(create_patient))
        .route(
            "/api/v1/patients/{patient_id}",
            get(get_patient).patch(update_patient),
        )
        .route(
            "/api/v1/patients/{patient_id}/archive",
            post(archive_patient),
        )
        .route(
            "/api/v1/patients/{patient_id}/staff",
            get(list_patient_staff).post(link_staff),
        )
        .route(
            "/api/v1/patients/{patient_id}/staff/history",
            get(list_staff_history),
        )
        .route(
            "/api/v1/patients/{patient_id}/staff/{user_id}",
            delete(unlink_staff),
        )
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct ListQuery {
    /// Include archived patients.
    #[serde(default)]
    pub archived: bool,
}

#[utoipa::path(get, path = "/api/v1/patients", tag = "patients", params(ListQuery),
    responses((status = 200, body = [Patient], description = "admins: all; others: linked patients")))]
pub async fn list_patients(
    State(state): State<AppState>,
    Staff(user): Staff,
    Query(q): Query<ListQuery>,
) -> Result<ApiJson<Vec<Patient>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::list(&mut conn, &user, q.archived).await?))
}

#[utoipa::path(post, path = "/api/v1/patients", tag = "patients", request_body = CreatePatient,
    responses((status = 201, body = Patient, description = "admins and therapists; a therapist is linked to the new patient"), (status = 403)))]
pub async fn create_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiJson(req): ApiJson<CreatePatient>,
) -> Result<(StatusCode, ApiJson<Patient>)> {
    let patient = service::create(&state.db, &user, req).await?;
    Ok((StatusCode::CREATED, ApiJson(patient)))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = Patient), (status = 404, description = "unknown or not linked")))]
pub async fn get_patient(mut p: StaffPatient) -> Result<ApiJson<Patient>> {
    Ok(ApiJson(service::get(&mut p.conn, &p.guard).await?))
}

#[utoipa::path(patch, path = "/api/v1/patients/{patient_id}", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)), request_body = UpdatePatient,
    responses((status = 200, body = Patient, description = "admins and linked therapists"), (status = 403), (status = 404)))]
pub async fn update_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
    ApiJson(req): ApiJson<UpdatePatient>,
) -> Result<ApiJson<Patient>> {
    Ok(ApiJson(
        service::update(&state.db, &user, patient_id, req).await?,
    ))
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/archive", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = Patient, description = "admins and linked therapists; data is kept"), (status = 403), (status = 404)))]
pub async fn archive_patient(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
) -> Result<ApiJson<Patient>> {
    Ok(ApiJson(
        service::archive(&state.db, &user, patient_id).await?,
    ))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/staff", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [LinkedStaff]), (status = 404)))]
pub async fn list_patient_staff(mut p: StaffPatient) -> Result<ApiJson<Vec<LinkedStaff>>> {
    Ok(ApiJson(service::staff(&mut p.conn, &p.guard).await?))
}

/// Who was linked to or unlinked from the patient, and the account history (creation,
/// password changes, edits) of everyone ever linked, newest first.
#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/staff/history", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [AuditEntry]), (status = 404)))]
pub async fn list_staff_history(mut p: StaffPatient) -> Result<ApiJson<Vec<AuditEntry>>> {
    Ok(ApiJson(
        service::staff_history(&mut p.conn, &p.guard).await?,
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LinkStaff {
    /// A staff user's id (text, so that an unknown one is named: 422 on `user_id`).
    pub user_id: String,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/staff", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path)), request_body = LinkStaff,
    responses((status = 200, body = [LinkedStaff], description = "admins only"), (status = 403), (status = 404)))]
pub async fn link_staff(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
    ApiJson(req): ApiJson<LinkStaff>,
) -> Result<ApiJson<Vec<LinkedStaff>>> {
    let target: UserId = req
        .user_id
        .parse()
        .map_err(|_| ApiError::invalid("user_id", "no such user"))?;
    Ok(ApiJson(
        service::link(&state.db, &user, patient_id, target).await?,
    ))
}

#[utoipa::path(delete, path = "/api/v1/patients/{patient_id}/staff/{user_id}", tag = "patients", params(("patient_id" = crate::domain::PatientId, Path), ("user_id" = crate::domain::UserId, Path)),
    responses((status = 204, description = "admins only"), (status = 403), (status = 404)))]
pub async fn unlink_staff(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath((patient_id, user_id)): ApiPath<(PatientId, UserId)>,
) -> Result<StatusCode> {
    service::unlink(&state.db, &user, patient_id, user_id).await?;
    Ok(StatusCode::NO_CONTENT)
}
