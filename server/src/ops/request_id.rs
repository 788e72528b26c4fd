//! Request ids: every request gets an `x-request-id` (the caller's, if it sent one, else a fresh
//! UUID), the id is a field of the request's tracing span — so every log line of the request
//! carries it — and the response echoes it, so a user's report can be matched to the logs.
//! A caller's id longer than [`MAX_LEN`] or with characters outside `[A-Za-z0-9._:-]` is replaced
//! by a fresh one, never echoed or logged.
//!
//! An ordinary answer is logged at DEBUG, not INFO: robots poll every few seconds, and a line per
//! request was most of the work of a plan poll (issue 14: 605,000 lines in 18 s under load). A
//! slow answer (over [`SLOW`]) is a WARN line and a server error an ERROR line, both with the id.
use std::time::Duration;

use axum::extract::Request;
use axum::http::{HeaderName, Response};
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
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
pub fn set_layer() -> SetRequestIdLayer<MakeRequestUuid> {
    SetRequestIdLayer::new(HEADER, MakeRequestUuid)
}

/// Copies the id onto the response.
pub fn propagate_layer() -> PropagateRequestIdLayer {
    PropagateRequestIdLayer::new(HEADER)
}

/// An answer taking longer than this is logged at WARN.
pub const SLOW: Duration = Duration::from_secs(1);

/// The trace layer with its span maker and a line per response ([`Answered`]).
pub type RequestTrace = TraceLayer<
    tower_http::classify::SharedClassifier<tower_http::classify::ServerErrorsAsFailures>,
    fn(&Request) -> tracing::Span,
    tower_http::trace::DefaultOnRequest,
    Answered,
>;

/// The request span: method, path (never the query string, never headers, so
/// no token or cookie reaches the logs) and the request id; a line per response.
pub fn trace_layer() -> RequestTrace {
    TraceLayer::new_for_http()
        .make_span_with(make_span as fn(&Request) -> tracing::Span)
        .on_response(Answered)
}

/// The response line: WARN when slower than [`SLOW`], else DEBUG (status and latency).
#[derive(Debug, Clone, Copy)]
pub struct Answered;

impl<B> OnResponse<B> for Answered {
    fn on_response(self, response: &Response<B>, latency: Duration, _: &Span) {
        let status = response.status().as_u16();
        if latency >= SLOW {
            tracing::warn!(status, ms = latency.as_millis() as u64, "slow answer");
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
    tracing::info_span!(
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

    #[test]
    fn a_long_empty_or_odd_id_is_replaced() {
        assert!(!fits(&[b'a'; MAX_LEN + 1]));
        assert!(!fits(b""));
        assert!(!fits(b"two words"));
        assert!(!fits(b"a\"quote"));
        assert!(!fits("caf\u{e9}".as_bytes()));
    }
}
