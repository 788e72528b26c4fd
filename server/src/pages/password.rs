//! `/password`: a user sets their own password. A user who signed in with a one-time password
//! is sent here before any other page (see [`crate::auth::web::PageUser`]).
use std::net::SocketAddr;

use askama::Template;
use axum::extract::{ConnectInfo, State};
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Errors, Nav, field_error, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::auth::web::{AccountUser, PASSWORD_PAGE};
use crate::service::users;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route(PASSWORD_PAGE, get(show_password).post(submit_password))
}

#[derive(Template)]
#[template(path = "password.html")]
struct PasswordPage {
    title: String,
    nav: Nav,
    /// Still a one-time password: say why this page comes first.
    first: bool,
    errors: Errors,
}

fn page(user: &AccountUser, errors: Errors) -> PasswordPage {
    PasswordPage {
        title: "Choose your password".into(),
        nav: Nav::from(&user.0),
        first: user.0.user.must_change_password,
        errors,
    }
}

async fn show_password(user: AccountUser) -> HtmlTemplate<PasswordPage> {
    HtmlTemplate(page(&user, Errors::default()))
}

#[derive(Deserialize)]
struct PasswordForm {
    csrf: String,
    current: String,
    new: String,
    confirm: String,
}

async fn submit_password(
    State(state): State<AppState>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    user: AccountUser,
    Form(form): Form<PasswordForm>,
) -> Result<Response, PageError> {
    require_csrf(&user.0, &form.csrf)?;
    let mut errors = Errors::default();
    if form.new != form.confirm {
        errors.add("confirm", "The two new passwords differ.");
    } else if let Err(e) = users::change_password(
        &state.db,
        &state.login_limiter,
        &addr.ip().to_string(),
        &user.0.user,
        &form.current,
        &form.new,
        Some(&user.0.csrf),
    )
    .await
    {
        let (field, message) = field_error(e)?;
        errors.add(&field, &message);
    }
    if errors.is_empty() {
        return Ok(Redirect::to("/patients").into_response());
    }
    let status = axum::http::StatusCode::UNPROCESSABLE_ENTITY;
    Ok((status, HtmlTemplate(page(&user, errors))).into_response())
}
