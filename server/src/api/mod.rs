//! The JSON API under `/api/v1`: one router per resource, merged here.
pub mod adherence;
pub mod advice_sets;
pub mod audit;
pub mod auth;
pub mod catalogue;
pub mod drift;
pub mod fhir;
pub mod goals;
pub mod inference;
pub mod negotiate;
pub mod openapi;
pub mod patients;
pub mod plans;
pub mod reports;
pub mod robot;
pub mod robots;
pub mod sessions;
pub mod teaching;
pub mod users;

use std::collections::HashMap;

use axum::Router;
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::routing::get;
use sqlx::Any;
use sqlx::pool::PoolConnection;

use crate::auth::Staff;
use crate::domain::PatientId;
use crate::error::ApiError;
use crate::extract::{ApiJson, ApiPath};
use crate::service::PatientGuard;
use crate::state::AppState;

/// The opening of every `/patients/{patient_id}/…` read: the staff caller (401 first), a
/// connection, and the guard of the patient in the path (404 when unknown or not linked). The
/// handler then calls one service function with `&mut conn` and `&guard`.
pub struct StaffPatient {
    pub conn: PoolConnection<Any>,
    pub guard: PatientGuard,
}

impl FromRequestParts<AppState> for StaffPatient {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let Staff(user) = Staff::from_request_parts(parts, state).await?;
        let ApiPath(params) =
            ApiPath::<HashMap<String, String>>::from_request_parts(parts, state).await?;
        let patient: PatientId = params
            .get("patient_id")
            .and_then(|s| s.parse().ok())
            .ok_or(ApiError::NotFound)?;
        let (conn, guard) = PatientGuard::open(&state.db, &user, patient).await?;
        Ok(StaffPatient { conn, guard })
    }
}

/// Every `/api/v1` route, with its whole path: merged into the app, not nested (a nested router
/// rewrites every request's URI on the way in, per level: issue 14).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/health", get(health))
        .merge(openapi::router())
        .merge(auth::router())
        .merge(users::router())
        .merge(patients::router())
        .merge(catalogue::router())
        .merge(advice_sets::router())
        .merge(goals::router())
        .merge(robots::router())
        .merge(sessions::router())
        .merge(inference::router())
        .merge(teaching::router())
        .merge(plans::router())
        .merge(reports::router())
        .merge(drift::router())
        .merge(adherence::router())
        .merge(audit::router())
        .merge(fhir::router())
        .merge(robot::router())
}

/// Liveness.
#[utoipa::path(get, path = "/api/v1/health", tag = "meta", responses((status = 200, description = "the server is up")))]
pub async fn health() -> ApiJson<serde_json::Value> {
    ApiJson(serde_json::json!({ "status": "ok", "protocol_version": protocol::PROTOCOL_VERSION }))
}
