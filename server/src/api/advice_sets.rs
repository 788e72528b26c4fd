//! `/advice-sets`: the tasks goals are made of. Any staff member reads; therapists add.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use serde::Deserialize;

use crate::auth::Staff;
use crate::auth::access::require_role;
use crate::db;
use crate::db::advice_sets::AdviceSet;
use crate::domain::Role;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/advice-sets",
            get(list_advice_sets).post(create_advice_set),
        )
        .route("/advice-sets/{key}", get(get_advice_set))
}

#[utoipa::path(get, path = "/api/v1/advice-sets", tag = "advice sets",
    responses((status = 200, body = [AdviceSet])))]
pub async fn list_advice_sets(
    State(state): State<AppState>,
    Staff(_user): Staff,
) -> Result<ApiJson<Vec<AdviceSet>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(db::advice_sets::list(&mut conn).await?))
}

#[utoipa::path(get, path = "/api/v1/advice-sets/{key}", tag = "advice sets",
    responses((status = 200, body = AdviceSet), (status = 404)))]
pub async fn get_advice_set(
    State(state): State<AppState>,
    Staff(_user): Staff,
    Path(key): Path<String>,
) -> Result<ApiJson<AdviceSet>> {
    let mut conn = state.db.acquire().await?;
    db::advice_sets::get(&mut conn, &key)
        .await?
        .map(ApiJson)
        .ok_or(ApiError::NotFound)
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateAdviceSet {
    /// Lowercase letters, digits and `_`, e.g. `shoulder_stiffness`.
    pub key: String,
    pub title: String,
    /// Default advice text for goals of this set.
    pub advice_text: String,
    /// Body-part groups of the catalogue this set targets (at least one).
    pub target_groups: Vec<String>,
    /// Default `prehab-rsi`.
    #[serde(default)]
    pub catalogue: Option<String>,
}

#[utoipa::path(post, path = "/api/v1/advice-sets", tag = "advice sets", request_body = CreateAdviceSet,
    responses((status = 201, body = AdviceSet, description = "therapists only"), (status = 403), (status = 409), (status = 422)))]
pub async fn create_advice_set(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiJson(req): ApiJson<CreateAdviceSet>,
) -> Result<(StatusCode, ApiJson<AdviceSet>)> {
    require_role(&user, Role::Therapist)?;
    let key_ok = (2..=64).contains(&req.key.len())
        && req
            .key
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !key_ok {
        return Err(ApiError::invalid(
            "key",
            "key must be 2-64 lowercase letters, digits or `_`",
        ));
    }
    if req.title.trim().is_empty() || req.title.len() > 200 {
        return Err(ApiError::invalid("title", "title must be 1-200 characters"));
    }
    if req.advice_text.trim().is_empty() || req.advice_text.len() > 4000 {
        return Err(ApiError::invalid(
            "advice_text",
            "advice text must be 1-4000 characters",
        ));
    }
    let catalogue = req
        .catalogue
        .unwrap_or_else(|| protocol::CATALOGUE_PREHAB_RSI.to_string());
    let mut tx = db::begin_write(&state.db).await?;
    let known = db::advice_sets::catalogue_groups(&mut tx, &catalogue).await?;
    if known.is_empty() {
        return Err(ApiError::invalid("catalogue", "no such catalogue"));
    }
    if req.target_groups.is_empty() {
        return Err(ApiError::invalid(
            "target_groups",
            "name at least one body-part group",
        ));
    }
    let mut groups: Vec<String> = Vec::new();
    for (i, g) in req.target_groups.iter().enumerate() {
        if !known.contains(g) {
            return Err(ApiError::invalid(
                format!("target_groups[{i}]"),
                format!("`{g}` is not a group of catalogue {catalogue}"),
            ));
        }
        if !groups.contains(g) {
            groups.push(g.clone());
        }
    }
    if db::advice_sets::get(&mut tx, &req.key).await?.is_some() {
        return Err(ApiError::Conflict {
            message: "an advice set with this key exists".into(),
            field: Some("key".into()),
        });
    }
    groups.sort();
    let set = AdviceSet {
        key: req.key,
        catalogue,
        title: req.title.trim().into(),
        advice_text: req.advice_text.trim().into(),
        target_groups: groups,
        builtin: false,
    };
    db::advice_sets::insert(&mut tx, &set, &user.id).await?;
    tx.commit().await?;
    Ok((StatusCode::CREATED, ApiJson(set)))
}
