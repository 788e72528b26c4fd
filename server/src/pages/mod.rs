//! Server-rendered pages (askama): login, the password form, patient list, patient page, goal editor, robot
//! plan, inference jobs and the caregiver report. They work without JavaScript; every form
//! carries the session's CSRF token; patient data is read through the same service functions
//! as the API's ([`crate::service`]), so pages authorise, validate and audit exactly as the
//! API does. Shared pieces (navigation, form errors, CSRF, path ids) are in [`layout`].
mod admin;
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
mod sessions;
mod teaching;
mod template;
mod words;

use askama::Template;
use axum::Router;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::auth::web::PageUser;
use crate::state::AppState;
use layout::Nav;
pub use template::HtmlTemplate;

/// Every page route.
pub fn router() -> Router<AppState> {
    Router::new()
        .merge(login::router())
        .merge(admin::router())
        .merge(password::router())
        .merge(patients::router())
        .merge(goals::router())
        .merge(robots::router())
        .merge(jobs::router())
        .merge(plan::router())
        .merge(reports::router())
        .merge(sessions::router())
        // Browsers ask for /favicon.ico whatever the page links; answer with the icon it links.
        .route(
            "/favicon.ico",
            axum::routing::get(|| async {
                axum::response::Redirect::permanent("/static/favicon.svg")
            }),
        )
        .layer(axum::middleware::from_fn(origin::refuse_cross_site))
}

#[derive(Template)]
#[template(path = "error.html")]
struct ErrorPage {
    title: String,
    status: u16,
    message: String,
    /// The signed-in user's navigation, when known ([`keep_navigation`] adds it).
    nav: Option<Nav>,
}

/// What an HTML error page says, kept on its response so that [`keep_navigation`] can draw it
/// again with the signed-in user's navigation.
#[derive(Debug, Clone)]
struct ErrorShown {
    title: String,
    status: u16,
    message: String,
}

/// What [`keep_navigation`] needs of a request: its session cookie, and only off the API
/// (robots poll there).
pub fn navigation_cookie(req: &axum::extract::Request) -> Option<axum::http::HeaderValue> {
    if crate::routes::is_api(req.uri().path()) {
        return None;
    }
    req.headers().get(axum::http::header::COOKIE).cloned()
}

/// Draws an HTML error page again with the navigation and sign-out of the user who met it (a
/// 403 or 404 is not the end of the session). Errors happen outside any one page, so the user
/// is looked up here (from the request's [`navigation_cookie`]), only when an error page is
/// answered; applied once, by `routes::app`'s outer middleware.
pub async fn keep_navigation(
    state: &AppState,
    cookie: Option<axum::http::HeaderValue>,
    response: Response,
) -> Response {
    let (Some(shown), Some(cookie)) = (response.extensions().get::<ErrorShown>().cloned(), cookie)
    else {
        return response;
    };
    let (mut user_parts, ()) = axum::http::Request::new(()).into_parts();
    user_parts
        .headers
        .insert(axum::http::header::COOKIE, cookie);
    use axum::extract::FromRequestParts;
    let Ok(user) = PageUser::from_request_parts(&mut user_parts, state).await else {
        return response;
    };
    let page = ErrorPage {
        title: shown.title,
        status: shown.status,
        message: shown.message,
        nav: Some(Nav::from(&user)),
    };
    let (mut parts, _) = response.into_parts();
    let (fresh, body) = (
        StatusCode::from_u16(shown.status).unwrap_or(parts.status),
        HtmlTemplate(page),
    )
        .into_response()
        .into_parts();
    parts.headers.remove(axum::http::header::CONTENT_LENGTH);
    for (k, v) in fresh.headers.iter() {
        parts.headers.insert(k, v.clone());
    }
    Response::from_parts(parts, body)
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
                tracing::error!(request_id = %crate::ops::request_id::current(), error = ?e, "page failed");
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
        let shown = ErrorShown {
            title: status.canonical_reason().unwrap_or("Error").to_string(),
            status: status.as_u16(),
            message: message.to_string(),
        };
        let page = ErrorPage {
            title: shown.title.clone(),
            status: shown.status,
            message: shown.message.clone(),
            nav: None,
        };
        let mut response = (status, HtmlTemplate(page)).into_response();
        response.extensions_mut().insert(shown);
        response
    }
}
