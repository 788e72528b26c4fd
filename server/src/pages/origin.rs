//! Form posts from another site are refused (403) before any handler runs, beside the CSRF token
//! (defence in depth: the token stops a forged form, this stops it even if a token leaked).
//! A browser names the page a form was sent from in `Origin`; a post whose `Origin` names another
//! site is refused. Our pages send `Referrer-Policy: no-referrer`, under which a browser sends
//! `Origin: null` even from our own pages, so for `null` (and without `Origin`) the Fetch
//! Metadata header `Sec-Fetch-Site` decides: `cross-site` and `same-site` are refused. A request
//! naming neither is let through to the CSRF check (old browsers, scripts).
use axum::extract::Request;
use axum::http::{HeaderMap, HeaderName, Method, Uri, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::PageError;

const SEC_FETCH_SITE: HeaderName = HeaderName::from_static("sec-fetch-site");
const X_FORWARDED_HOST: HeaderName = HeaderName::from_static("x-forwarded-host");

/// Middleware over the page routes.
pub async fn refuse_cross_site(req: Request, next: Next) -> Response {
    let safe = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if !safe && !same_site(req.headers()) {
        tracing::warn!(
            request_id = %crate::ops::request_id::current(),
            "a form post from another site was refused"
        );
        return PageError::Forbidden.into_response();
    }
    next.run(req).await
}

/// Whether the headers show the request came from our own pages, or show nothing either way.
fn same_site(headers: &HeaderMap) -> bool {
    let text = |name: &HeaderName| headers.get(name).and_then(|v| v.to_str().ok());
    match text(&header::ORIGIN).filter(|o| *o != "null") {
        Some(origin) => {
            let Some(authority) = origin
                .parse::<Uri>()
                .ok()
                .and_then(|u| u.authority().map(|a| a.as_str().to_ascii_lowercase()))
            else {
                return false;
            };
            // Behind a reverse proxy the public host may arrive as X-Forwarded-Host.
            [header::HOST, X_FORWARDED_HOST]
                .iter()
                .filter_map(text)
                .any(|host| host.trim().eq_ignore_ascii_case(&authority))
        }
        None => !matches!(text(&SEC_FETCH_SITE), Some("cross-site" | "same-site")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&str, &str)]) -> HeaderMap {
        pairs
            .iter()
            .map(|(k, v)| {
                (
                    HeaderName::from_bytes(k.as_bytes()).unwrap(),
                    v.parse().unwrap(),
                )
            })
            .collect()
    }

    const HOST: (&str, &str) = ("host", "127.0.0.1:8080");

    #[test]
    fn a_post_from_our_own_origin_passes() {
        assert!(same_site(&headers(&[
            HOST,
            ("origin", "http://127.0.0.1:8080")
        ])));
        let h = headers(&[
            ("host", "backend:8080"),
            ("x-forwarded-host", "clinic.example"),
            ("origin", "https://clinic.example"),
        ]);
        assert!(same_site(&h));
    }

    #[test]
    fn a_post_from_another_origin_is_refused() {
        assert!(!same_site(&headers(&[
            HOST,
            ("origin", "https://evil.example")
        ])));
        assert!(!same_site(&headers(&[
            HOST,
            ("origin", "http://127.0.0.1:9999")
        ])));
        let h = headers(&[
            HOST,
            ("origin", "https://evil.example"),
            ("sec-fetch-site", "same-origin"),
        ]);
        assert!(!same_site(&h), "a named origin decides");
    }

    #[test]
    fn a_null_origin_is_judged_by_the_fetch_metadata() {
        let null = |site| headers(&[HOST, ("origin", "null"), ("sec-fetch-site", site)]);
        assert!(
            same_site(&null("same-origin")),
            "our own page under no-referrer"
        );
        assert!(!same_site(&null("cross-site")));
        assert!(!same_site(&null("same-site")));
    }

    #[test]
    fn without_origin_the_fetch_metadata_decides() {
        assert!(!same_site(&headers(&[
            HOST,
            ("sec-fetch-site", "cross-site")
        ])));
        assert!(same_site(&headers(&[
            HOST,
            ("sec-fetch-site", "same-origin")
        ])));
        assert!(same_site(&headers(&[HOST])));
    }
}
