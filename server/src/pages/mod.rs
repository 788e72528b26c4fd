//! Server-rendered pages (askama): login, the password form, patient list, patient page, goal editor, robot
//! plan, inference jobs and the caregiver report. They work without JavaScript; every form
//! carries the session's CSRF token; patient data is read through the same service functions
//! as the API's ([`crate::service`]), so pages authorise, validate and audit exactly as the
//! API does. Shared pieces (navigation, form errors, CSRF, path ids) are in [`layout`].
mod goals;
mod jobs;
mod layout;
mod login;
mod origin;
mod overview;
mod password;
mod patients;
mod plan;
mod reports;
mod robots;
mod template;
mod words;

use askama::Template;
use axum::Router;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::state::AppState;
pub use template::HtmlTemplate;

/// Every page route.
pub fn router() -> Router<AppState> {
    Router::new()
        .merge(login::router())
        .merge(password::router())
        .merge(patients::router())
        .merge(goals::router())
        .merge(robots::router())
        .merge(jobs::router())
        .merge(plan::router())
        .merge(reports::router())
        .layer(axum::middleware::from_fn(origin::refuse_cross_site))
}

#[derive(Template)]
#[template(path = "error.html")]
struct ErrorPage {
    title: String,
    status: u16,
    message: String,
}

/// An error on a page, answered with the HTML error page.
#[derive(Debug)]
pub enum PageError {
    NotFound,
    Forbidden,
    Status(StatusCode),
    Internal(anyhow::Error),
}

impl From<anyhow::Error> for PageError {
    fn from(e: anyhow::Error) -> Self {
        PageError::Internal(e)
    }
}

impl From<sqlx::Error> for PageError {
    fn from(e: sqlx::Error) -> Self {
        PageError::Internal(e.into())
    }
}

impl From<crate::error::ApiError> for PageError {
    fn from(e: crate::error::ApiError) -> Self {
        match e.status_code() {
            StatusCode::NOT_FOUND => PageError::NotFound,
            StatusCode::FORBIDDEN => PageError::Forbidden,
            s if s.is_server_error() => PageError::Internal(anyhow::anyhow!("{e:?}")),
            s => PageError::Status(s),
        }
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let status = match &self {
            PageError::NotFound => StatusCode::NOT_FOUND,
            PageError::Forbidden => StatusCode::FORBIDDEN,
            PageError::Status(s) => *s,
            PageError::Internal(e) => {
                tracing::error!(error = ?e, "page failed");
                StatusCode::INTERNAL_SERVER_ERROR
            }
        };
        let message = match status {
            StatusCode::NOT_FOUND => "There is no such page, or you may not see it.",
            StatusCode::FORBIDDEN => "You may not do this.",
            StatusCode::METHOD_NOT_ALLOWED => "This page does not accept that request.",
            StatusCode::REQUEST_TIMEOUT => "The request took too long.",
            StatusCode::PAYLOAD_TOO_LARGE => "The form was too large.",
            StatusCode::TOO_MANY_REQUESTS => "Too many attempts; try again later.",
            s if s.is_server_error() => "Something went wrong on our side. It has been logged.",
            _ => "The request could not be handled.",
        };
        let page = ErrorPage {
            title: status.canonical_reason().unwrap_or("Error").to_string(),
            status: status.as_u16(),
            message: message.to_string(),
        };
        (status, HtmlTemplate(page)).into_response()
    }
}
