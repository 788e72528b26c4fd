//! `/audit`: the audit log, for admins.
use axum::Router;
use axum::extract::{Query, State};
use axum::routing::get;
use serde::Deserialize;

use crate::auth::Staff;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::audit as service;
use crate::service::audit::{AuditEntry, AuditSearch};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/audit", get(list_audit))
}

#[derive(Debug, Deserialize, utoipa::IntoParams)]
pub struct AuditPaging {
    /// Default 200, max 5000.
    #[serde(default)]
    pub limit: Option<i64>,
    /// Skip this many of the newest matches first (paging).
    #[serde(default)]
    pub offset: Option<i64>,
}

#[utoipa::path(get, path = "/api/v1/audit", tag = "audit", params(AuditSearch, AuditPaging),
    responses((status = 200, body = [AuditEntry], description = "admins only; newest first"), (status = 403), (status = 422, description = "a filter that does not parse (the field is named)")))]
pub async fn list_audit(
    State(state): State<AppState>,
    Staff(user): Staff,
    Query(search): Query<AuditSearch>,
    Query(paging): Query<AuditPaging>,
) -> Result<ApiJson<Vec<AuditEntry>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(
        service::list(&mut conn, &user, &search, paging.limit, paging.offset).await?,
    ))
}
