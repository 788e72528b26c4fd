//! Cookie sessions and CSRF tokens for the browser pages.
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::response::{IntoResponse, Redirect, Response};
use axum_extra::extract::CookieJar;
use axum_extra::extract::cookie::{Cookie, SameSite};
use subtle::ConstantTimeEq;
use time::Duration;

use super::token;
use crate::db;
use crate::db::users::User;
use crate::state::AppState;

/// Name of the session cookie.
pub const SESSION_COOKIE: &str = "robota_session";
/// Name of the cookie holding the login form's CSRF token (before any session exists).
pub const LOGIN_CSRF_COOKIE: &str = "robota_login_csrf";

/// A cookie as every RobOTA cookie is set: HttpOnly, SameSite=Strict, Secure when configured.
pub fn cookie(
    state: &AppState,
    name: &'static str,
    value: String,
    max_age: Duration,
) -> Cookie<'static> {
    Cookie::build((name, value))
        .path("/")
        .http_only(true)
        .same_site(SameSite::Strict)
        .secure(state.config.secure_cookies)
        .max_age(max_age)
        .build()
}

/// A cookie that clears `name`.
pub fn removal(state: &AppState, name: &'static str) -> Cookie<'static> {
    cookie(state, name, String::new(), Duration::ZERO)
}

/// Starts a fresh session for `user` (a new id at every login, so no fixation).
pub async fn start_session(state: &AppState, user: &User) -> anyhow::Result<Cookie<'static>> {
    let value = token::random_string(32);
    let csrf = token::random_string(24);
    let hours = state.config.session_hours;
    let expires = db::timestamp(time::OffsetDateTime::now_utc() + Duration::hours(hours));
    let mut conn = state.db.acquire().await?;
    db::web_sessions::insert(&mut conn, &token::hash(&value), user.id, &csrf, &expires).await?;
    Ok(cookie(state, SESSION_COOKIE, value, Duration::hours(hours)))
}

/// Ends the session in `jar`, if any.
pub async fn end_session(state: &AppState, jar: &CookieJar) -> anyhow::Result<()> {
    if let Some(c) = jar.get(SESSION_COOKIE) {
        let mut conn = state.db.acquire().await?;
        db::web_sessions::delete(&mut conn, &token::hash(c.value())).await?;
    }
    Ok(())
}

/// Compares secrets in constant time (for equal lengths; a length is no secret).
pub fn same_secret(a: &str, b: &str) -> bool {
    a.as_bytes().ct_eq(b.as_bytes()).into()
}

/// A signed-in staff user on a page, with the session's CSRF token for forms.
#[derive(Debug, Clone)]
pub struct PageUser {
    pub user: User,
    pub csrf: String,
}

impl PageUser {
    /// Whether a submitted form carries this session's CSRF token.
    pub fn csrf_ok(&self, submitted: &str) -> bool {
        same_secret(&self.csrf, submitted)
    }
}

/// Where a user holding a one-time password is sent before any other page.
pub const PASSWORD_PAGE: &str = "/password";

/// Every page but the password page takes a user who has set their own password; one still
/// holding a one-time password is sent to [`PASSWORD_PAGE`] first.
impl FromRequestParts<AppState> for PageUser {
    type Rejection = Response;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Response> {
        let AccountUser(user) = AccountUser::from_request_parts(parts, state).await?;
        if user.user.must_change_password {
            return Err(Redirect::to(PASSWORD_PAGE).into_response());
        }
        Ok(user)
    }
}

/// A signed-in user on a page, also one still holding a one-time password: only the
/// password page takes it.
#[derive(Debug, Clone)]
pub struct AccountUser(pub PageUser);

impl FromRequestParts<AppState> for AccountUser {
    type Rejection = Response;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Response> {
        let jar = CookieJar::from_headers(&parts.headers);
        let Some(value) = jar.get(SESSION_COOKIE).map(|c| c.value().to_string()) else {
            return Err(Redirect::to("/login").into_response());
        };
        let found = async {
            let mut conn = state.db.acquire().await?;
            db::web_sessions::find(&mut conn, &token::hash(&value)).await
        }
        .await;
        match found {
            Ok(Some((user, csrf))) => Ok(AccountUser(PageUser { user, csrf })),
            Ok(None) => Err(Redirect::to("/login").into_response()),
            Err(e) => Err(crate::pages::PageError::from(anyhow::Error::from(e)).into_response()),
        }
    }
}

impl axum::extract::OptionalFromRequestParts<AppState> for PageUser {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Option<Self>, Self::Rejection> {
        Ok(
            <PageUser as FromRequestParts<AppState>>::from_request_parts(parts, state)
                .await
                .ok(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::same_secret;

    #[test]
    fn a_secret_is_the_same_as_itself_only() {
        assert!(same_secret("csrf-token-1234", "csrf-token-1234"));
        assert!(same_secret("", ""));
        assert!(!same_secret("csrf-token-1234", "csrf-token-1235"));
        assert!(!same_secret("csrf-token-1234", "Csrf-token-1234"));
    }

    #[test]
    fn a_prefix_or_extension_of_a_secret_is_not_the_secret() {
        assert!(!same_secret("csrf-token-1234", "csrf-token-123"));
        assert!(!same_secret("csrf-token-1234", "csrf-token-12345"));
        assert!(!same_secret("csrf-token-1234", ""));
        assert!(!same_secret("", "csrf-token-1234"));
    }
}
