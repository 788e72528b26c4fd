//! The plan's execution graph as a BehaviorTree.CPP v4 XML document: the HTTP side of
//! [`protocol::btcpp`] (which holds the translation, so that an agent could run it too):
//! the XML representation's ETag, and the error when there is no graph.
use protocol::ExecutionGraph;

use crate::error::{ApiError, Result};

/// The media type of the tree.
pub const MEDIA_TYPE: &str = "application/xml";

/// The tree of a plan's graph (`plan.graph`); 409 when the plan has none (no active goal today).
pub fn graph_tree(graph: Option<&ExecutionGraph>) -> Result<String> {
    let graph = graph.ok_or_else(|| ApiError::Conflict {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_xml_etag_differs_from_the_json_one() {
        assert_eq!(etag("\"p7\""), "\"p7.btcpp\"");
    }
}
