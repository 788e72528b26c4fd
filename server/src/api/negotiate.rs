//! Content negotiation: whether a request's `Accept` header prefers another representation to
//! JSON, the API's default. Written once for the sessions CSV and the plan's BehaviorTree.CPP
//! XML, so both read `q` values and wildcards the same way.
use axum::http::{HeaderMap, header};

/// Whether `Accept` prefers one of `media` to JSON: the highest `q` wins and, on a tie, the type
/// listed first; `*/*` and `application/*` count for JSON. No header, or none of `media` with a
/// `q` above 0, answers JSON.
pub fn prefers(headers: &HeaderMap, media: &[&str]) -> bool {
    let mut best: Option<(f64, bool)> = None;
    for value in headers.get_all(header::ACCEPT) {
        let Ok(value) = value.to_str() else { continue };
        for range in value.split(',') {
            let mut parts = range.split(';').map(str::trim);
            let kind = parts.next().unwrap_or_default().to_ascii_lowercase();
            let other = if media.contains(&kind.as_str()) {
                true
            } else if matches!(kind.as_str(), "application/json" | "application/*" | "*/*") {
                false
            } else {
                continue;
            };
            let q = parts
                .filter_map(|p| p.strip_prefix("q="))
                .find_map(|q| q.parse::<f64>().ok())
                .unwrap_or(1.0);
            if q > 0.0 && best.is_none_or(|(bq, _)| q > bq) {
                best = Some((q, other));
            }
        }
    }
    best.is_some_and(|(_, other)| other)
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn accept(v: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(v).unwrap());
        h
    }

    const CSV: &[&str] = &["text/csv"];
    const XML: &[&str] = &["application/xml", "text/xml"];

    #[test]
    fn another_type_only_when_the_client_prefers_it() {
        assert!(!prefers(&HeaderMap::new(), CSV), "JSON is the default");
        assert!(prefers(&accept("text/csv"), CSV));
        assert!(prefers(&accept("text/csv, application/json"), CSV));
        assert!(!prefers(&accept("application/json, text/csv"), CSV));
        assert!(!prefers(&accept("text/csv;q=0.5, application/json"), CSV));
        assert!(!prefers(&accept("text/csv;q=0"), CSV));
        assert!(!prefers(&accept("*/*"), CSV));
        assert!(!prefers(&accept("text/csv;q=0.5, */*"), CSV));
        assert!(prefers(&accept("application/xml"), XML));
        assert!(prefers(&accept("text/xml, application/json;q=0.5"), XML));
        assert!(!prefers(&accept("application/json, application/xml"), XML));
        assert!(!prefers(&accept("application/xml;q=0"), XML));
        assert!(
            !prefers(&accept("text/csv"), XML),
            "another type is not XML"
        );
    }
}
