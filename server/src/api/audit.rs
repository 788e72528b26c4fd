//! `/audit`: the audit log, for admins.
use axum::Router;
use axum::extract::{Query, State};
use axum::routing::get;
use serde::Deserialize;

use crate::auth::Staff;
use crate::domain::PatientId;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::audit as service;
use crate::service::audit::AuditEntry;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/audit", get(list_audit))
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct AuditQuery {
    #[serde(default)]
    pub patient_id: Option<PatientId>,
    /// Default 200, max 5000.
    #[serde(default)]
    pub limit: Option<i64>,
}

#[utoipa::path(get, path = "/api/v1/audit", tag = "audit", params(AuditQuery),
    responses((status = 200, body = [AuditEntry], description = "admins only; newest first"), (status = 403)))]
pub async fn list_audit(
    State(state): State<AppState>,
    Staff(user): Staff,
    Query(q): Query<AuditQuery>,
) -> Result<ApiJson<Vec<AuditEntry>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(
        service::list(&mut conn, &user, q.patient_id, q.limit).await?,
    ))
}
