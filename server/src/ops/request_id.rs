//! Request ids: every request gets an `x-request-id` (the caller's, if it sent one, else a fresh
//! UUID), the id is a field of the request's tracing span — so every log line of the request
//! carries it — and the response echoes it, so a user's report can be matched to the logs.
//! A caller's id longer than [`MAX_LEN`] or with characters outside `[A-Za-z0-9._:-]` is replaced
//! by a fresh one, never echoed or logged.
//!
//! An ordinary answer is logged at DEBUG, not INFO, and the request span is a DEBUG span: robots
//! poll every few seconds, and a line and a span per request were most of the work of a plan
//! poll (issue 14: 605,000 lines in 18 s under load; at `ROBOTA_LOG=warn` /healthz answered 1.6
//! times as many requests). So at the default level the id is not a span field; the lines that
//! are written during a request (WARN and ERROR: a slow answer over [`SLOW`], a server error, a
//! failure's cause) name it themselves, from [`current`]. At `ROBOTA_LOG=debug` every line of a
//! request carries it as before.
use std::time::Duration;

use axum::extract::Request;
use axum::http::{HeaderName, Response};
use tower_http::request_id::{
    MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer,
};
use tower_http::trace::{OnResponse, TraceLayer};
use tracing::Span;

/// The header that carries the id.
pub const HEADER: HeaderName = HeaderName::from_static("x-request-id");

/// The longest id kept from a caller (a UUID is 36).
pub const MAX_LEN: usize = 64;

/// Whether a caller's id is short and plain enough to repeat in the logs and the response.
fn fits(id: &[u8]) -> bool {
    !id.is_empty()
        && id.len() <= MAX_LEN
        && id
            .iter()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b':'))
}

/// Drops a caller's id that does not fit, so [`set_layer`] gives the request a fresh one
/// (outside it).
pub fn drop_unfit(mut req: Request) -> Request {
    let unfit = req
        .headers()
        .get_all(&HEADER)
        .iter()
        .enumerate()
        .any(|(i, v)| i > 0 || !fits(v.as_bytes()));
    if unfit {
        req.headers_mut().remove(&HEADER);
    }
    req
}

/// [`drop_unfit`] as the outermost layer: a plain function of the request (no boxed future).
pub fn drop_unfit_layer() -> tower::util::MapRequestLayer<fn(Request) -> Request> {
    tower::util::MapRequestLayer::new(drop_unfit as fn(Request) -> Request)
}

/// Sets the id on the request (outermost layer but for [`drop_unfit`]).
pub fn set_layer() -> SetRequestIdLayer<FreshId> {
    SetRequestIdLayer::new(HEADER, FreshId)
}

/// A fresh id: a random (version 4) UUID from the thread's generator, not the operating system's
/// (`MakeRequestUuid` asked the kernel for 16 bytes on every request; an id needs to be unique,
/// not secret).
#[derive(Debug, Clone, Copy)]
pub struct FreshId;

impl MakeRequestId for FreshId {
    fn make_request_id<B>(&mut self, _: &axum::http::Request<B>) -> Option<RequestId> {
        let id = uuid::Builder::from_random_bytes(rand::random()).into_uuid();
        let mut text = [0u8; uuid::fmt::Hyphenated::LENGTH];
        let value = axum::http::HeaderValue::from_str(id.hyphenated().encode_lower(&mut text));
        value.ok().map(RequestId::new)
    }
}

/// Copies the id onto the response.
pub fn propagate_layer() -> PropagateRequestIdLayer {
    PropagateRequestIdLayer::new(HEADER)
}

/// An answer taking longer than this is logged at WARN.
pub const SLOW: Duration = Duration::from_secs(1);

/// The trace layer with its span maker and a line per response ([`Answered`], which also logs
/// server errors, so the layer's own failure line is off).
pub type RequestTrace = TraceLayer<
    tower_http::classify::SharedClassifier<tower_http::classify::ServerErrorsAsFailures>,
    fn(&Request) -> tracing::Span,
    tower_http::trace::DefaultOnRequest,
    Answered,
    tower_http::trace::DefaultOnBodyChunk,
    tower_http::trace::DefaultOnEos,
    (),
>;

/// The request span: method, path (never the query string, never headers, so
/// no token or cookie reaches the logs) and the request id; a line per response.
pub fn trace_layer() -> RequestTrace {
    TraceLayer::new_for_http()
        .make_span_with(make_span as fn(&Request) -> tracing::Span)
        .on_response(Answered)
        .on_failure(())
}

tokio::task_local! {
    /// The id of the request this task serves ([`scope_layer`]).
    static CURRENT: axum::http::HeaderValue;
}

/// The id of the request being served ("-" outside one), for the lines a request writes at the
/// default level.
pub fn current() -> String {
    CURRENT
        .try_with(|id| id.to_str().unwrap_or("-").to_string())
        .unwrap_or_else(|_| "-".into())
}

/// Serves each request with its id as [`current`] (inside [`set_layer`], which gives it one).
#[derive(Debug, Clone, Copy)]
pub struct ScopeLayer;

/// [`ScopeLayer`] (a plain wrapper: a task-local, no boxed future).
pub fn scope_layer() -> ScopeLayer {
    ScopeLayer
}

impl<S> tower::Layer<S> for ScopeLayer {
    type Service = Scoped<S>;
    fn layer(&self, inner: S) -> Scoped<S> {
        Scoped(inner)
    }
}

/// The service of [`ScopeLayer`].
#[derive(Debug, Clone)]
pub struct Scoped<S>(S);

impl<S, B> tower::Service<axum::http::Request<B>> for Scoped<S>
where
    S: tower::Service<axum::http::Request<B>>,
{
    type Response = S::Response;
    type Error = S::Error;
    type Future = tokio::task::futures::TaskLocalFuture<axum::http::HeaderValue, S::Future>;

    fn poll_ready(
        &mut self,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Result<(), Self::Error>> {
        self.0.poll_ready(cx)
    }

    fn call(&mut self, req: axum::http::Request<B>) -> Self::Future {
        let id = req
            .headers()
            .get(&HEADER)
            .cloned()
            .unwrap_or_else(|| axum::http::HeaderValue::from_static("-"));
        CURRENT.scope(id, self.0.call(req))
    }
}

/// The response line: ERROR for a server error, WARN when slower than [`SLOW`], else DEBUG
/// (status and latency).
#[derive(Debug, Clone, Copy)]
pub struct Answered;

impl<B> OnResponse<B> for Answered {
    fn on_response(self, response: &Response<B>, latency: Duration, _: &Span) {
        let status = response.status().as_u16();
        if response.status().is_server_error() {
            let ms = latency.as_millis() as u64;
            tracing::error!(request_id = %current(), status, ms, "server error");
        } else if latency >= SLOW {
            let ms = latency.as_millis() as u64;
            tracing::warn!(request_id = %current(), status, ms, "slow answer");
        } else {
            tracing::debug!(status, us = latency.as_micros() as u64, "answered");
        }
    }
}

fn make_span(req: &Request) -> tracing::Span {
    let id = req
        .headers()
        .get(&HEADER)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-");
    tracing::debug_span!(
        "request",
        request_id = %id,
        method = %req.method(),
        path = %req.uri().path(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_plain_id_is_kept() {
        assert!(fits(b"trace-me-42"));
        assert!(fits(b"3f2b8c1e-0d4a-4b8e-9c1a-7a2d5e6f8b90"));
        assert!(fits(&[b'a'; MAX_LEN]));
    }

    #[tokio::test]
    async fn the_current_id_is_the_served_requests() {
        use tower::{ServiceExt, service_fn};
        assert_eq!(current(), "-");
        let echo = service_fn(|_: axum::http::Request<()>| async {
            Ok::<_, std::convert::Infallible>(current())
        });
        let req = axum::http::Request::builder()
            .header(HEADER, "trace-me-42")
            .body(())
            .unwrap();
        let seen = tower::Layer::layer(&scope_layer(), echo)
            .oneshot(req)
            .await
            .unwrap();
        assert_eq!(seen, "trace-me-42");
    }

    #[test]
    fn fresh_ids_are_distinct_version_4_uuids() {
        let req = axum::http::Request::new(());
        let id = |()| {
            let made = FreshId.make_request_id(&req).expect("an id");
            let text = made.header_value().to_str().unwrap().to_string();
            assert!(fits(text.as_bytes()));
            assert_eq!(uuid::Uuid::parse_str(&text).unwrap().get_version_num(), 4);
            text
        };
        assert_ne!(id(()), id(()));
    }

    #[test]
    fn a_long_empty_or_odd_id_is_replaced() {
        assert!(!fits(&[b'a'; MAX_LEN + 1]));
        assert!(!fits(b""));
        assert!(!fits(b"two words"));
        assert!(!fits(b"a\"quote"));
        assert!(!fits("caf\u{e9}".as_bytes()));
    }
}
