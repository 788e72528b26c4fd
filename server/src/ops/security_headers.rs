//! Security headers. Every response gets `X-Content-Type-Options: nosniff`; pages (everything
//! outside `/api`) also get a CSP that allows no inline script, frame denial and no referrer,
//! and HTML responses `Cache-Control: no-store` because they hold health data.
use axum::http::{HeaderValue, header};
use axum::response::Response;

/// The pages' Content-Security-Policy: only same-origin scripts, styles, images (SVG charts
/// may be inline `data:` images), no framing, forms post only here.
pub const CSP: &str = "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; \
img-src 'self' data:; frame-ancestors 'none'; form-action 'self'; base-uri 'none'; object-src 'none'";

/// Adds the headers to a response to a request for a page (`page`) or the API (applied once,
/// by `routes::app`'s outer middleware).
pub fn add(page: bool, mut response: Response) -> Response {
    let h = response.headers_mut();
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if page {
        h.insert(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(CSP),
        );
        h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
        h.insert(
            header::REFERRER_POLICY,
            HeaderValue::from_static("no-referrer"),
        );
        let html = h
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|ct| ct.starts_with("text/html"));
        if html {
            h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
        }
    }
    response
}
