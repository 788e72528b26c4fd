//! `/users`: staff accounts, managed by admins.
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, patch, post};
use serde::{Deserialize, Serialize};

use crate::auth::Staff;
use crate::domain::{Role, UserId};
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::users::{self as service, UpdateUser, UserView};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/users", get(list_users).post(create_user))
        .route("/api/v1/users/{user_id}", patch(update_user))
        .route(
            "/api/v1/users/{user_id}/reset-password",
            post(reset_password),
        )
}

#[utoipa::path(get, path = "/api/v1/users", tag = "users",
    responses((status = 200, body = [UserView]), (status = 403)))]
pub async fn list_users(
    State(state): State<AppState>,
    Staff(user): Staff,
) -> Result<ApiJson<Vec<UserView>>> {
    let mut conn = state.db.acquire().await?;
    let users = service::list(&mut conn, &user).await?;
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
    let (user, password) = service::create(
        &state.db,
        &admin,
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

#[utoipa::path(patch, path = "/api/v1/users/{user_id}", tag = "users", params(("user_id" = crate::domain::UserId, Path)), request_body = UpdateUser,
    responses((status = 200, body = UserView), (status = 403), (status = 404)))]
pub async fn update_user(
    State(state): State<AppState>,
    Staff(admin): Staff,
    ApiPath(user_id): ApiPath<UserId>,
    ApiJson(req): ApiJson<UpdateUser>,
) -> Result<ApiJson<UserView>> {
    let mut conn = state.db.acquire().await?;
    let user = service::update(&mut conn, &admin, user_id, &req).await?;
    Ok(ApiJson(user.into()))
}

#[utoipa::path(post, path = "/api/v1/users/{user_id}/reset-password", tag = "users", params(("user_id" = crate::domain::UserId, Path)),
    responses((status = 200, body = CreatedUser, description = "admins only: a new one-time password, shown this once; the user's page sessions end and they must set their own password at sign-in"),
        (status = 403), (status = 404), (status = 422, description = "your own account (use /me/password)")))]
pub async fn reset_password(
    State(state): State<AppState>,
    Staff(admin): Staff,
    ApiPath(user_id): ApiPath<UserId>,
) -> Result<ApiJson<CreatedUser>> {
    let (user, password) = service::reset_password(&state.db, &admin, user_id).await?;
    Ok(ApiJson(CreatedUser {
        user: user.into(),
        password,
    }))
}
