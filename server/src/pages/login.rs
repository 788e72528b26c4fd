//! `/login`, `/logout` and the root redirect.
use std::net::SocketAddr;

use askama::Template;
use axum::extract::{ConnectInfo, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::{Form, Router};
use axum_extra::extract::CookieJar;
use serde::Deserialize;

use super::{HtmlTemplate, PageError};
use crate::auth::web::{self, LOGIN_CSRF_COOKIE, PageUser, SESSION_COOKIE};
use crate::auth::{self, LoginError, token};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(root))
        .route("/login", get(show_login).post(submit_login))
        .route("/logout", axum::routing::post(logout))
}

#[derive(Template)]
#[template(path = "login.html")]
struct LoginPage {
    title: String,
    csrf: String,
    username: String,
    error: Option<String>,
}

async fn root(user: Option<PageUser>) -> Redirect {
    match user {
        Some(_) => Redirect::to("/patients"),
        None => Redirect::to("/login"),
    }
}

fn login_page(
    state: &AppState,
    jar: CookieJar,
    status: StatusCode,
    username: String,
    error: Option<String>,
) -> Response {
    // A fresh CSRF token for the login form, bound to this browser by a cookie.
    let csrf = token::random_string(24);
    let jar = jar.add(web::cookie(
        state,
        LOGIN_CSRF_COOKIE,
        csrf.clone(),
        time::Duration::hours(1),
    ));
    let page = LoginPage {
        title: "Sign in".into(),
        csrf,
        username,
        error,
    };
    (status, jar, HtmlTemplate(page)).into_response()
}

async fn show_login(
    State(state): State<AppState>,
    user: Option<PageUser>,
    jar: CookieJar,
) -> Response {
    if user.is_some() {
        return Redirect::to("/patients").into_response();
    }
    login_page(&state, jar, StatusCode::OK, String::new(), None)
}

#[derive(Deserialize)]
struct LoginForm {
    username: String,
    password: String,
    csrf: String,
}

async fn submit_login(
    State(state): State<AppState>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    jar: CookieJar,
    Form(form): Form<LoginForm>,
) -> Result<Response, PageError> {
    let expected = jar.get(LOGIN_CSRF_COOKIE).map(|c| c.value().to_string());
    if !expected.is_some_and(|e| web::same_secret(&e, &form.csrf)) {
        return Ok(login_page(
            &state,
            jar,
            StatusCode::FORBIDDEN,
            form.username,
            Some("The form expired; please sign in again.".into()),
        ));
    }
    match auth::login(
        &state,
        &addr.ip().to_string(),
        &form.username,
        &form.password,
    )
    .await
    {
        Ok(user) => {
            web::end_session(&state, &jar).await?;
            let session = web::start_session(&state, &user).await?;
            let jar = jar
                .remove(web::removal(&state, LOGIN_CSRF_COOKIE))
                .add(session);
            // A one-time password leads to the password form before anything else.
            let next = if user.must_change_password {
                web::PASSWORD_PAGE
            } else {
                "/patients"
            };
            Ok((jar, Redirect::to(next)).into_response())
        }
        Err(LoginError::RateLimited) => Ok(login_page(
            &state,
            jar,
            StatusCode::TOO_MANY_REQUESTS,
            form.username,
            Some("Too many failed attempts. Try again in a few minutes.".into()),
        )),
        Err(LoginError::BadCredentials) => Ok(login_page(
            &state,
            jar,
            StatusCode::UNAUTHORIZED,
            form.username,
            Some("Wrong username or password.".into()),
        )),
        Err(LoginError::Internal(e)) => Err(PageError::Internal(e)),
    }
}

#[derive(Deserialize)]
struct LogoutForm {
    csrf: String,
}

async fn logout(
    State(state): State<AppState>,
    user: PageUser,
    jar: CookieJar,
    Form(form): Form<LogoutForm>,
) -> Result<Response, PageError> {
    if !user.csrf_ok(&form.csrf) {
        return Err(PageError::Forbidden);
    }
    web::end_session(&state, &jar).await?;
    let jar = jar.remove(web::removal(&state, SESSION_COOKIE));
    Ok((jar, Redirect::to("/login")).into_response())
}
