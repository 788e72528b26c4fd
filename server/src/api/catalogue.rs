//! `/catalogues`: activity options. Any staff member reads; admins add options.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use protocol::CatalogueEntry;
use serde::Deserialize;

use crate::auth::Staff;
use crate::auth::access::require_role;
use crate::db;
use crate::domain::{OptionId, Role};
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/catalogues", get(list_catalogues))
        .route(
            "/catalogues/{catalogue}/options",
            get(list_options).post(create_option),
        )
}

#[utoipa::path(get, path = "/api/v1/catalogues", tag = "catalogue",
    responses((status = 200, description = "catalogue names")))]
pub async fn list_catalogues(
    State(state): State<AppState>,
    Staff(_user): Staff,
) -> Result<ApiJson<Vec<String>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(db::catalogue::list_catalogues(&mut conn).await?))
}

#[utoipa::path(get, path = "/api/v1/catalogues/{catalogue}/options", tag = "catalogue",
    responses((status = 200, description = "the catalogue's options (protocol::CatalogueEntry)"), (status = 404)))]
pub async fn list_options(
    State(state): State<AppState>,
    Staff(_user): Staff,
    Path(catalogue): Path<String>,
) -> Result<ApiJson<Vec<CatalogueEntry>>> {
    let mut conn = state.db.acquire().await?;
    let options = db::catalogue::list_options(&mut conn, &catalogue).await?;
    if options.is_empty() {
        return Err(ApiError::NotFound);
    }
    Ok(ApiJson(options))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateOption {
    /// `<group>.<variant>`; must agree with `group` and `variant`.
    pub id: String,
    pub group: String,
    /// `standing` or `non_standing`.
    pub variant: String,
    pub title: String,
    pub instructions: String,
    #[serde(default)]
    pub media_url: Option<String>,
}

#[utoipa::path(post, path = "/api/v1/catalogues/{catalogue}/options", tag = "catalogue", request_body = CreateOption,
    responses((status = 201, description = "admins only"), (status = 403), (status = 409), (status = 422)))]
pub async fn create_option(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(catalogue): Path<String>,
    ApiJson(req): ApiJson<CreateOption>,
) -> Result<(StatusCode, ApiJson<CatalogueEntry>)> {
    require_role(&user, Role::Admin)?;
    let id = OptionId::parse(&req.id).map_err(|m| ApiError::invalid("id", m))?;
    if id.group() != req.group {
        return Err(ApiError::invalid(
            "group",
            "group must match the id's group",
        ));
    }
    if id.variant() != req.variant {
        return Err(ApiError::invalid(
            "variant",
            "variant must match the id's variant",
        ));
    }
    if req.title.trim().is_empty() || req.title.len() > 200 {
        return Err(ApiError::invalid("title", "title must be 1-200 characters"));
    }
    if req.instructions.trim().is_empty() || req.instructions.len() > 4000 {
        return Err(ApiError::invalid(
            "instructions",
            "instructions must be 1-4000 characters",
        ));
    }
    if let Some(url) = &req.media_url
        && !(url.starts_with("https://") || url.starts_with("http://") || url.starts_with('/'))
    {
        return Err(ApiError::invalid(
            "media_url",
            "media link must be an http(s) URL",
        ));
    }
    let mut tx = db::begin_write(&state.db).await?;
    if db::catalogue::list_options(&mut tx, &catalogue)
        .await?
        .is_empty()
    {
        return Err(ApiError::NotFound);
    }
    if db::catalogue::get_option(&mut tx, &catalogue, id.as_str())
        .await?
        .is_some()
    {
        return Err(ApiError::Conflict {
            message: "an option with this id exists".into(),
            field: Some("id".into()),
        });
    }
    let entry = CatalogueEntry {
        id: id.to_string(),
        group: req.group,
        variant: req.variant,
        title: req.title.trim().into(),
        instructions: req.instructions.trim().into(),
        media_url: req.media_url,
    };
    db::catalogue::insert_option(&mut tx, &catalogue, &entry).await?;
    tx.commit().await?;
    Ok((StatusCode::CREATED, ApiJson(entry)))
}
