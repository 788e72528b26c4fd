//! `/catalogues`: activity options. Any staff member reads; admins add and retire options.
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
use protocol::CatalogueEntry;

use crate::auth::Staff;
use crate::domain::CatalogueName;
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::catalogue::{self as service, CreateOption, StoredOption};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/catalogues", get(list_catalogues))
        .route(
            "/api/v1/catalogues/{catalogue}/options",
            get(list_options).post(create_option),
        )
        .route(
            "/api/v1/catalogues/{catalogue}/options/{option_id}/retire",
            post(retire_option),
        )
}

#[utoipa::path(get, path = "/api/v1/catalogues", tag = "catalogue",
    responses((status = 200, description = "catalogue names")))]
pub async fn list_catalogues(
    State(state): State<AppState>,
    Staff(_user): Staff,
) -> Result<ApiJson<Vec<String>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::catalogues(&mut conn).await?))
}

#[utoipa::path(get, path = "/api/v1/catalogues/{catalogue}/options", tag = "catalogue", params(("catalogue" = String, Path)),
    responses((status = 200, description = "the catalogue's options (protocol::CatalogueEntry and `retired_at`, null while offered)"), (status = 404)))]
pub async fn list_options(
    State(state): State<AppState>,
    Staff(_user): Staff,
    ApiPath(catalogue): ApiPath<CatalogueName>,
) -> Result<ApiJson<Vec<StoredOption>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::options(&mut conn, &catalogue).await?))
}

#[utoipa::path(post, path = "/api/v1/catalogues/{catalogue}/options", tag = "catalogue", params(("catalogue" = String, Path)), request_body = CreateOption,
    responses((status = 201, description = "admins only; the id is `<group>.<variant>.<name>` of a group and variant the engine defines (422 naming `group`, `variant` or `id` otherwise)"), (status = 403), (status = 409), (status = 422)))]
pub async fn create_option(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(catalogue): ApiPath<CatalogueName>,
    ApiJson(req): ApiJson<CreateOption>,
) -> Result<(StatusCode, ApiJson<CatalogueEntry>)> {
    let entry = service::create_option(&state.db, &user, &catalogue, req).await?;
    Ok((StatusCode::CREATED, ApiJson(entry)))
}

#[utoipa::path(post, path = "/api/v1/catalogues/{catalogue}/options/{option_id}/retire", tag = "catalogue",
    params(("catalogue" = String, Path), ("option_id" = String, Path)),
    responses((status = 200, description = "admins only; the option, kept for history and old logs, no longer offered in plans and rankings"),
        (status = 403), (status = 404), (status = 409, description = "the catalogue's last offered option")))]
pub async fn retire_option(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath((catalogue, option_id)): ApiPath<(CatalogueName, String)>,
) -> Result<ApiJson<StoredOption>> {
    Ok(ApiJson(
        service::retire_option(&state.db, &user, &catalogue, &option_id).await?,
    ))
}
