//! Request ids: every request gets an `x-request-id` (the caller's, if it sent one, else a fresh
//! UUID), the id is a field of the request's tracing span — so every log line of the request
//! carries it — and the response echoes it, so a user's report can be matched to the logs.
//! A caller's id longer than [`MAX_LEN`] or with characters outside `[A-Za-z0-9._:-]` is replaced
//! by a fresh one, never echoed or logged.
use axum::extract::Request;
use axum::http::HeaderName;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnResponse, TraceLayer};
use tracing::Level;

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
pub async fn drop_unfit(mut req: Request) -> Request {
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

/// Sets the id on the request (outermost layer but for [`drop_unfit`]).
pub fn set_layer() -> SetRequestIdLayer<MakeRequestUuid> {
    SetRequestIdLayer::new(HEADER, MakeRequestUuid)
}

/// Copies the id onto the response.
pub fn propagate_layer() -> PropagateRequestIdLayer {
    PropagateRequestIdLayer::new(HEADER)
}

/// The trace layer with its span maker and an INFO line per response.
pub type RequestTrace = TraceLayer<
    tower_http::classify::SharedClassifier<tower_http::classify::ServerErrorsAsFailures>,
    fn(&Request) -> tracing::Span,
    tower_http::trace::DefaultOnRequest,
    DefaultOnResponse,
>;

/// The request span: method, path (never the query string, never headers, so
/// no token or cookie reaches the logs) and the request id; one INFO line per response.
pub fn trace_layer() -> RequestTrace {
    TraceLayer::new_for_http()
        .make_span_with(make_span as fn(&Request) -> tracing::Span)
        .on_response(DefaultOnResponse::new().level(Level::INFO))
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
