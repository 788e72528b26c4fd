//! `/advice-sets`: the tasks goals are made of. Any staff member reads; therapists add.
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::get;

use crate::auth::Staff;
use crate::db::advice_sets::AdviceSet;
use crate::domain::AdviceSetKey;
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::catalogue::{self as service, CreateAdviceSet};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/advice-sets",
            get(list_advice_sets).post(create_advice_set),
        )
        .route("/api/v1/advice-sets/{key}", get(get_advice_set))
}

#[utoipa::path(get, path = "/api/v1/advice-sets", tag = "advice sets",
    responses((status = 200, body = [AdviceSet])))]
pub async fn list_advice_sets(
    State(state): State<AppState>,
    Staff(_user): Staff,
) -> Result<ApiJson<Vec<AdviceSet>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::advice_sets(&mut conn).await?))
}

#[utoipa::path(get, path = "/api/v1/advice-sets/{key}", tag = "advice sets", params(("key" = String, Path)),
    responses((status = 200, body = AdviceSet), (status = 404)))]
pub async fn get_advice_set(
    State(state): State<AppState>,
    Staff(_user): Staff,
    ApiPath(key): ApiPath<AdviceSetKey>,
) -> Result<ApiJson<AdviceSet>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::advice_set(&mut conn, &key).await?))
}

#[utoipa::path(post, path = "/api/v1/advice-sets", tag = "advice sets", request_body = CreateAdviceSet,
    responses((status = 201, body = AdviceSet, description = "therapists only"), (status = 403), (status = 409), (status = 422)))]
pub async fn create_advice_set(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiJson(req): ApiJson<CreateAdviceSet>,
) -> Result<(StatusCode, ApiJson<AdviceSet>)> {
    let set = service::create_advice_set(&state.db, &user, req).await?;
    Ok((StatusCode::CREATED, ApiJson(set)))
}
