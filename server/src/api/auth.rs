//! `/auth/login` (a personal token for a username and password), `/me`, `/me/password` and
//! `/tokens`.
use std::net::SocketAddr;

use axum::Router;
use axum::extract::{ConnectInfo, State};
use axum::http::StatusCode;
use axum::routing::{delete, get, post};
use serde::{Deserialize, Serialize};

use crate::auth::{self, Staff, StaffAccount};
use crate::db::tokens::ApiToken;
use crate::domain::{Role, TokenId, UserId};
use crate::error::{ApiError, Result};
use crate::extract::{ApiJson, ApiPath};
use crate::service::users::{self, NewToken};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/auth/login", post(login))
        .route("/api/v1/me", get(get_me))
        .route("/api/v1/me/password", post(change_password))
        .route("/api/v1/tokens", get(list_tokens).post(create_token))
        .route("/api/v1/tokens/{token_id}", delete(revoke_token))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginRequest {
    pub username: String,
    pub password: String,
    /// Label of the token to create.
    #[serde(default)]
    pub token_name: Option<String>,
    /// Replaces the password at this sign-in; required (403 `password_change_required` until
    /// it is sent) when the password is a one-time one an admin was shown.
    #[serde(default)]
    pub new_password: Option<String>,
}

/// The caller, as the API sees them.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Me {
    pub id: UserId,
    pub username: String,
    pub display_name: String,
    pub role: Role,
    /// Still holding a one-time password: nothing but `/me` and `/me/password` until changed.
    pub must_change_password: bool,
}

/// Creates a personal API token after checking username and password (rate limited). A
/// one-time password gets no token (403 `password_change_required`) until the request also
/// carries `new_password`, which then replaces it.
#[utoipa::path(post, path = "/api/v1/auth/login", tag = "auth", request_body = LoginRequest,
    responses((status = 201, body = NewToken), (status = 401), (status = 403), (status = 422), (status = 429)))]
pub async fn login(
    State(state): State<AppState>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    ApiJson(req): ApiJson<LoginRequest>,
) -> Result<(StatusCode, ApiJson<NewToken>)> {
    let user = auth::login(&state, &addr.ip().to_string(), &req.username, &req.password).await?;
    match &req.new_password {
        Some(new) => users::set_password_at_sign_in(&state.db, &user, &req.password, new).await?,
        None if user.must_change_password => return Err(ApiError::PasswordChangeRequired),
        None => {}
    }
    let name = req.token_name.unwrap_or_else(|| "login".into());
    let mut conn = state.db.acquire().await?;
    let new = users::issue_token(&mut conn, user.id, &name).await?;
    Ok((StatusCode::CREATED, ApiJson(new)))
}

#[utoipa::path(get, path = "/api/v1/me", tag = "auth", responses((status = 200, body = Me), (status = 401)))]
pub async fn get_me(StaffAccount(user): StaffAccount) -> ApiJson<Me> {
    ApiJson(Me {
        id: user.id,
        username: user.username,
        display_name: user.display_name,
        role: user.role,
        must_change_password: user.must_change_password,
    })
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ChangePassword {
    /// The password now.
    pub current: String,
    /// 12-128 characters, at least 5 different ones, not containing the username.
    pub new: String,
}

/// Changes the caller's own password (also while it is a one-time one). A wrong current
/// password counts towards the sign-in limits (429 beyond them).
#[utoipa::path(post, path = "/api/v1/me/password", tag = "auth", request_body = ChangePassword,
    responses((status = 204), (status = 401), (status = 422), (status = 429)))]
pub async fn change_password(
    State(state): State<AppState>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    StaffAccount(user): StaffAccount,
    ApiJson(req): ApiJson<ChangePassword>,
) -> Result<StatusCode> {
    let client = addr.ip().to_string();
    users::change_password(
        &state.db,
        &state.login_limiter,
        &client,
        &user,
        &req.current,
        &req.new,
        None,
    )
    .await?;
    Ok(StatusCode::NO_CONTENT)
}

#[utoipa::path(get, path = "/api/v1/tokens", tag = "auth", responses((status = 200, body = [ApiToken])))]
pub async fn list_tokens(
    State(state): State<AppState>,
    Staff(user): Staff,
) -> Result<ApiJson<Vec<ApiToken>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(users::tokens(&mut conn, &user).await?))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateToken {
    pub name: String,
}

#[utoipa::path(post, path = "/api/v1/tokens", tag = "auth", request_body = CreateToken,
    responses((status = 201, body = NewToken)))]
pub async fn create_token(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiJson(req): ApiJson<CreateToken>,
) -> Result<(StatusCode, ApiJson<NewToken>)> {
    let mut conn = state.db.acquire().await?;
    let new = users::issue_token(&mut conn, user.id, &req.name).await?;
    Ok((StatusCode::CREATED, ApiJson(new)))
}

#[utoipa::path(delete, path = "/api/v1/tokens/{token_id}", tag = "auth", params(("token_id" = crate::domain::TokenId, Path)),
    responses((status = 204), (status = 404)))]
pub async fn revoke_token(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(token_id): ApiPath<TokenId>,
) -> Result<StatusCode> {
    let mut conn = state.db.acquire().await?;
    users::revoke_token(&mut conn, &user, token_id).await?;
    Ok(StatusCode::NO_CONTENT)
}
