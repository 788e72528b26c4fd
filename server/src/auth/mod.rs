//! Who is calling: staff bearer tokens and robot bearer tokens for the API, cookie sessions
//! for pages, and the login check they share.
pub mod access;
pub mod password;
pub mod rate_limit;
pub mod token;
pub mod web;

use axum::extract::FromRequestParts;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;

use crate::db;
use crate::db::robots::Robot;
use crate::db::users::User;
use crate::error::ApiError;
use crate::state::AppState;

/// The bearer token of a request, if any.
fn bearer(parts: &Parts) -> Option<&str> {
    let value = parts.headers.get(AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then_some(token.trim())
}

/// A staff user authenticated by a personal API token who has set their own password (a user
/// still holding a one-time password gets 403 `password_change_required`).
#[derive(Debug, Clone)]
pub struct Staff(pub User);

impl FromRequestParts<AppState> for Staff {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let StaffAccount(user) = StaffAccount::from_request_parts(parts, state).await?;
        if user.must_change_password {
            return Err(ApiError::PasswordChangeRequired);
        }
        Ok(Staff(user))
    }
}

/// Any staff user authenticated by a personal API token, also one who must still replace a
/// one-time password: only `/me` and `/me/password` take it.
#[derive(Debug, Clone)]
pub struct StaffAccount(pub User);

impl FromRequestParts<AppState> for StaffAccount {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let token = bearer(parts).ok_or(ApiError::Unauthorized)?;
        if token.starts_with(token::ROBOT_PREFIX) {
            return Err(ApiError::forbidden(
                "robot tokens are valid only on /api/v1/robot/*",
            ));
        }
        let mut conn = state.db.acquire().await?;
        let user = db::tokens::authenticate(&mut conn, &token::hash(token))
            .await?
            .ok_or(ApiError::Unauthorized)?;
        Ok(StaffAccount(user))
    }
}

/// A robot authenticated by its token (from memory while no revocation happened since it was
/// read: `cache::robots`); its `last_seen_at` is refreshed when older than
/// [`db::robots::SEEN_REFRESH`].
#[derive(Debug, Clone)]
pub struct RobotAuth(pub Robot);

impl FromRequestParts<AppState> for RobotAuth {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let token = bearer(parts).ok_or(ApiError::Unauthorized)?;
        if token.starts_with(token::STAFF_PREFIX) {
            return Err(ApiError::forbidden(
                "staff tokens are not valid on /api/v1/robot/*",
            ));
        }
        let robot = state
            .caches
            .robots
            .authenticate(&state.db, &token::hash(token))
            .await?
            .ok_or(ApiError::Unauthorized)?;
        Ok(RobotAuth(robot))
    }
}

/// Why a login failed.
#[derive(Debug)]
pub enum LoginError {
    /// Too many recent failures for this address and username.
    RateLimited,
    /// Wrong username or password (never says which).
    BadCredentials,
    Internal(anyhow::Error),
}

impl From<sqlx::Error> for LoginError {
    fn from(e: sqlx::Error) -> Self {
        LoginError::Internal(e.into())
    }
}

impl From<LoginError> for ApiError {
    fn from(e: LoginError) -> Self {
        match e {
            LoginError::RateLimited => ApiError::TooManyRequests,
            LoginError::BadCredentials => ApiError::Unauthorized,
            LoginError::Internal(e) => ApiError::Internal(e),
        }
    }
}

// A valid argon2 hash of a random string, verified against when the username is unknown so
// that both failures take the same time.
const DUMMY_HASH: &str = "$argon2id$v=19$m=19456,t=2,p=1$c29tZXNhbHRzb21lc2FsdA$Kx0vBRC0xrVtmyR3qLqNmJ0cYbBYsBqCZC7cFtmOlNA";

/// Checks a username and password. The attempt is counted by the limiter before the password is
/// checked (per address and username, per username, per address) and taken back on success.
pub async fn login(
    state: &AppState,
    client: &str,
    username: &str,
    password: &str,
) -> Result<User, LoginError> {
    let username = username.trim().to_ascii_lowercase();
    let attempt = state
        .login_limiter
        .begin(client, &username)
        .map_err(|_| LoginError::RateLimited)?;
    let mut conn = state.db.acquire().await?;
    let user = db::users::find_by_username(&mut conn, &username).await?;
    drop(conn);
    let stored = user
        .as_ref()
        .map_or(DUMMY_HASH.to_string(), |u| u.password_hash.clone());
    let ok = password::verify(password.to_string(), stored)
        .await
        .map_err(LoginError::Internal)?;
    match user {
        Some(user) if ok && !user.disabled => {
            attempt.succeeded();
            Ok(user)
        }
        _ => {
            drop(attempt);
            Err(LoginError::BadCredentials)
        }
    }
}
