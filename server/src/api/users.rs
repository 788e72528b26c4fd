//! `/users`: staff accounts, managed by admins.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, patch};
use serde::{Deserialize, Serialize};

use crate::accounts;
use crate::auth::Staff;
use crate::auth::access::require_role;
use crate::db;
use crate::db::users::User;
use crate::domain::Role;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/users", get(list_users).post(create_user))
        .route("/users/{user_id}", patch(update_user))
}

/// A staff user as the API shows it (never the password hash).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct UserView {
    pub id: String,
    pub username: String,
    pub display_name: String,
    pub role: String,
    pub disabled: bool,
    pub created_at: String,
}

impl From<User> for UserView {
    fn from(u: User) -> Self {
        UserView {
            id: u.id,
            username: u.username,
            display_name: u.display_name,
            role: u.role,
            disabled: u.disabled,
            created_at: u.created_at,
        }
    }
}

#[utoipa::path(get, path = "/api/v1/users", tag = "users",
    responses((status = 200, body = [UserView]), (status = 403)))]
pub async fn list_users(
    State(state): State<AppState>,
    Staff(user): Staff,
) -> Result<ApiJson<Vec<UserView>>> {
    require_role(&user, Role::Admin)?;
    let mut conn = state.db.acquire().await?;
    let users = db::users::list(&mut conn).await?;
    Ok(ApiJson(users.into_iter().map(Into::into).collect()))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateUser {
    pub username: String,
    pub role: Role,
    #[serde(default)]
    pub display_name: Option<String>,
}

/// The new user and its one-time password.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct CreatedUser {
    pub user: UserView,
    pub password: String,
}

#[utoipa::path(post, path = "/api/v1/users", tag = "users", request_body = CreateUser,
    responses((status = 201, body = CreatedUser), (status = 403), (status = 409)))]
pub async fn create_user(
    State(state): State<AppState>,
    Staff(admin): Staff,
    ApiJson(req): ApiJson<CreateUser>,
) -> Result<(StatusCode, ApiJson<CreatedUser>)> {
    require_role(&admin, Role::Admin)?;
    let mut conn = state.db.acquire().await?;
    let (user, password) = accounts::create_user(
        &mut conn,
        &req.username,
        req.display_name.as_deref(),
        req.role,
    )
    .await?;
    Ok((
        StatusCode::CREATED,
        ApiJson(CreatedUser {
            user: user.into(),
            password,
        }),
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdateUser {
    #[serde(default)]
    pub display_name: Option<String>,
    /// A disabled user can neither sign in nor use tokens.
    #[serde(default)]
    pub disabled: Option<bool>,
}

#[utoipa::path(patch, path = "/api/v1/users/{user_id}", tag = "users", request_body = UpdateUser,
    responses((status = 200, body = UserView), (status = 403), (status = 404)))]
pub async fn update_user(
    State(state): State<AppState>,
    Staff(admin): Staff,
    Path(user_id): Path<String>,
    ApiJson(req): ApiJson<UpdateUser>,
) -> Result<ApiJson<UserView>> {
    require_role(&admin, Role::Admin)?;
    if let Some(name) = &req.display_name
        && (name.trim().is_empty() || name.len() > 200)
    {
        return Err(ApiError::invalid(
            "display_name",
            "display name must be 1-200 characters",
        ));
    }
    if req.disabled == Some(true) && user_id == admin.id {
        return Err(ApiError::invalid("disabled", "you cannot disable yourself"));
    }
    let mut conn = state.db.acquire().await?;
    let n = db::users::update(
        &mut conn,
        &user_id,
        req.display_name.as_deref().map(str::trim),
        req.disabled,
    )
    .await?;
    if n == 0 {
        return Err(ApiError::NotFound);
    }
    let user = db::users::find_by_id(&mut conn, &user_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    Ok(ApiJson(user.into()))
}
