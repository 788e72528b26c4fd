//! The one place where every feature's router is merged and the cross-cutting layers applied.
use std::time::Duration;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{StatusCode, Uri, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::services::ServeDir;
use tower_http::timeout::TimeoutLayer;

use crate::error::{ApiError, body_for_status};
use crate::state::AppState;
use crate::{api, pages};

/// The whole application. New features add `.merge(feature::router())` to `api::router()` (JSON)
/// or `pages::router()` (HTML).
pub fn app(state: AppState) -> Router {
    let timeout = Duration::from_secs(state.config.request_timeout_s);
    let body_cap = state.config.max_body_bytes;
    let static_dir = state.config.static_dir.clone();
    crate::ops::recorder::handle();
    Router::new()
        .merge(api::router())
        .merge(pages::router())
        .merge(crate::ops::router())
        // Only routed requests, so the label is the route template, never a raw id.
        .route_layer(middleware::from_fn(crate::ops::recorder::track))
        .nest_service("/static", ServeDir::new(static_dir))
        .fallback(fallback)
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            timeout,
        ))
        .layer(DefaultBodyLimit::max(body_cap))
        // Inside `edge`, so a panic's bare 500 gets the error shape (JSON under /api).
        .layer(CatchPanicLayer::custom(panic_response))
        // Outside the timeout so that its bare 408 gets the error shape too.
        .layer(middleware::from_fn_with_state(state.clone(), edge))
        .layer(crate::ops::request_id::propagate_layer())
        .layer(crate::ops::request_id::trace_layer())
        .layer(crate::ops::request_id::scope_layer())
        // Outermost, so the trace span and every layer inside see the id.
        .layer(crate::ops::request_id::set_layer())
        .layer(crate::ops::request_id::drop_unfit_layer())
        .with_state(state)
}

/// What every answer gets, in one middleware: each `from_fn` layer costs every request a boxed
/// future and a clone of the stack inside it, and these were a third of a plan poll's time
/// (issue 14; `routes/layer_cost.rs` measures). In their order as layers, inside out: an
/// oversized request head is refused ([`head_refused`]); a bare or plain-text error gets the
/// error shape ([`shape_errors`]); an HTML error page keeps the signed-in user's navigation
/// (`pages::keep_navigation`); the security headers (`ops::security_headers`).
async fn edge(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let api = is_api(req.uri().path());
    let cookie = pages::navigation_cookie(&req);
    let response = match head_refused(&req) {
        Some(status) => status.into_response(),
        None => next.run(req).await,
    };
    let response = shape_errors(api, response);
    let response = pages::keep_navigation(&state, cookie, response).await;
    crate::ops::security_headers::add(!api, response)
}

/// A handler panicked: log it, count it, and answer a bare 500 that `shape_errors` shapes. The
/// connection stays up and the client gets an answer instead of a dropped socket.
fn panic_response(err: Box<dyn std::any::Any + Send + 'static>) -> Response {
    let what = err
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| err.downcast_ref::<&str>().copied())
        .unwrap_or("a panic without a message");
    tracing::error!(request_id = %crate::ops::request_id::current(), panic = what, "handler panicked");
    crate::ops::recorder::handler_panicked();
    (StatusCode::INTERNAL_SERVER_ERROR, "internal error").into_response()
}

async fn fallback(uri: Uri) -> Response {
    if is_api(uri.path()) {
        ApiError::NotFound.into_response()
    } else {
        pages::PageError::NotFound.into_response()
    }
}

/// Whether a path belongs to the JSON API (errors there are JSON, elsewhere HTML).
pub fn is_api(path: &str) -> bool {
    path == "/api" || path.starts_with("/api/")
}

/// The longest path and query answered (414 beyond).
pub const MAX_URI_BYTES: usize = 8 * 1024;
/// The most header fields, and their total size, answered (431 beyond).
pub const MAX_HEADERS: usize = 100;
pub const MAX_HEADER_BYTES: usize = 32 * 1024;

/// The status refusing an oversized request head (414, 431), answered in the error shape
/// ([`edge`]). hyper's own limits are set above these (see `startup`); only a head past those (a
/// URI over 64 KiB, over 200 fields, over ~400 KB) still gets hyper's bare status.
fn head_refused(req: &Request) -> Option<StatusCode> {
    let uri = req.uri().path_and_query().map_or(0, |pq| pq.as_str().len());
    if uri > MAX_URI_BYTES {
        return Some(StatusCode::URI_TOO_LONG);
    }
    let headers = req.headers();
    let bytes: usize = headers
        .iter()
        .map(|(k, v)| k.as_str().len() + v.len() + 4)
        .sum();
    (headers.len() > MAX_HEADERS || bytes > MAX_HEADER_BYTES)
        .then_some(StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE)
}

/// Gives bare or plain-text error responses (from layers and framework rejections: 405, 408,
/// 413, bad path parameters …) the same shape as handler errors: JSON under /api (`api`), HTML
/// elsewhere.
fn shape_errors(api: bool, response: Response) -> Response {
    let status = response.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let plain = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_none_or(|ct| ct.starts_with("text/plain"));
    if !plain {
        return response;
    }
    let (mut parts, _) = response.into_parts();
    let fresh = if api {
        (status, axum::Json(body_for_status(status))).into_response()
    } else {
        pages::PageError::Status(status).into_response()
    };
    let (fresh_parts, body) = fresh.into_parts();
    parts.headers.remove(header::CONTENT_LENGTH);
    for (k, v) in fresh_parts.headers.iter() {
        parts.headers.insert(k, v.clone());
    }
    Response::from_parts(parts, body)
}

#[cfg(test)]
mod layer_cost;

#[cfg(test)]
mod tests {
    use axum::body::Body;
    use axum::routing::get;
    use tower::ServiceExt;

    use super::*;

    fn panics_total() -> u64 {
        crate::ops::recorder::handle()
            .render()
            .lines()
            .find_map(|l| l.strip_prefix("robota_http_panics_total "))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0)
    }

    #[tokio::test]
    async fn a_panicking_handler_answers_the_json_500_and_is_counted() {
        let before = panics_total();
        // The same two layers, in the same order, as `app`.
        let app: Router = Router::new()
            .route(
                "/api/v1/boom",
                get(|| async {
                    if true {
                        panic!("boom");
                    }
                }),
            )
            .layer(CatchPanicLayer::custom(panic_response))
            .layer(middleware::from_fn(|req: Request, next: Next| async move {
                let api = is_api(req.uri().path());
                shape_errors(api, next.run(req).await)
            }));
        let req = Request::builder()
            .uri("/api/v1/boom")
            .body(Body::empty())
            .unwrap();
        let response = app.oneshot(req).await.unwrap();
        assert_eq!(response.status(), StatusCode::INTERNAL_SERVER_ERROR);
        let body = axum::body::to_bytes(response.into_body(), 1 << 16)
            .await
            .unwrap();
        let json: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"error": "internal", "message": "internal error"})
        );
        assert!(panics_total() > before, "the panic is counted");
    }
}
