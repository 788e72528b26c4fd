//! `/audit`: the audit log, for admins.
use axum::Router;
use axum::extract::{Query, State};
use axum::routing::get;
use serde::Deserialize;

use crate::auth::Staff;
use crate::auth::access::require_role;
use crate::db;
use crate::db::audit::AuditEntry;
use crate::domain::Role;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/audit", get(list_audit))
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct AuditQuery {
    #[serde(default)]
    pub patient_id: Option<String>,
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
    require_role(&user, Role::Admin)?;
    let mut conn = state.db.acquire().await?;
    let limit = q.limit.unwrap_or(200).clamp(1, 5000);
    Ok(ApiJson(
        db::audit::list(&mut conn, q.patient_id.as_deref(), limit).await?,
    ))
}
