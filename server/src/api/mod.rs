//! The JSON API under `/api/v1`: one router per resource, merged here.
pub mod advice_sets;
pub mod audit;
pub mod auth;
pub mod catalogue;
pub mod goals;
pub mod inference;
pub mod openapi;
pub mod patients;
pub mod plans;
pub mod reports;
pub mod robot;
pub mod robots;
pub mod sessions;
pub mod users;

use axum::Router;
use axum::routing::get;

use crate::extract::ApiJson;
use crate::state::AppState;

/// Every `/api/v1` route (paths relative to `/api/v1`).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/health", get(health))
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
        .merge(plans::router())
        .merge(reports::router())
        .merge(audit::router())
        .nest("/robot", robot::router())
}

/// Liveness.
#[utoipa::path(get, path = "/api/v1/health", tag = "meta", responses((status = 200, description = "the server is up")))]
pub async fn health() -> ApiJson<serde_json::Value> {
    ApiJson(serde_json::json!({ "status": "ok", "protocol_version": protocol::PROTOCOL_VERSION }))
}
