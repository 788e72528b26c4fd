//! The plan's execution graph as a BehaviorTree.CPP v4 XML document: the HTTP side of
//! [`protocol::btcpp`] (which holds the translation, so that an agent could run it too):
//! content negotiation, the XML representation's ETag, and the error when there is no graph.
use axum::http::{HeaderMap, header};
use protocol::Plan;

use crate::error::{ApiError, Result};

/// The media type of the tree.
pub const MEDIA_TYPE: &str = "application/xml";

/// The tree of the plan's graph; 409 when the plan has none (no active goal today).
pub fn plan_tree(plan: &Plan) -> Result<String> {
    let graph = plan.graph.as_ref().ok_or_else(|| ApiError::Conflict {
        message: "the patient has no active goal today, so there is no execution graph to export"
            .into(),
        field: None,
    })?;
    // The compiler's graphs always have a tree form (tested); another shape is our bug.
    protocol::btcpp::to_behavior_tree(graph).map_err(|e| ApiError::Internal(e.into()))
}

/// The XML representation's strong ETag, derived from the JSON one (`"p7"` → `"p7.btcpp"`):
/// two representations of one URL must not share a strong validator.
pub fn etag(json_etag: &str) -> String {
    match json_etag.strip_suffix('"') {
        Some(open) => format!("{open}.btcpp\""),
        None => format!("{json_etag}.btcpp"),
    }
}

/// Whether the request's `Accept` prefers XML (`application/xml` or `text/xml`) to JSON. JSON
/// stays the default: no header, `*/*`, or a tie all answer JSON.
pub fn wants_xml(headers: &HeaderMap) -> bool {
    let mut xml = 0.0_f64;
    let mut json = 0.0_f64;
    for value in headers.get_all(header::ACCEPT) {
        let Ok(value) = value.to_str() else { continue };
        for range in value.split(',') {
            let mut parts = range.split(';').map(str::trim);
            let media = parts.next().unwrap_or("").to_ascii_lowercase();
            let q = parts
                .filter_map(|p| p.strip_prefix("q="))
                .find_map(|q| q.parse::<f64>().ok())
                .unwrap_or(1.0);
            match media.as_str() {
                "application/xml" | "text/xml" => xml = xml.max(q),
                "application/json" | "application/*" | "*/*" => json = json.max(q),
                _ => {}
            }
        }
    }
    xml > 0.0 && xml > json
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

    #[test]
    fn xml_is_chosen_only_when_preferred_to_json() {
        assert!(wants_xml(&accept("application/xml")));
        assert!(wants_xml(&accept("text/xml, application/json;q=0.5")));
        assert!(!wants_xml(&accept("application/json, application/xml")));
        assert!(!wants_xml(&accept("*/*")));
        assert!(!wants_xml(&accept("application/xml;q=0")));
        assert!(!wants_xml(&HeaderMap::new()));
    }

    #[test]
    fn the_xml_etag_differs_from_the_json_one() {
        assert_eq!(etag("\"p7\""), "\"p7.btcpp\"");
    }
}
