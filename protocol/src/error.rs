//! The one error body every `/api/v1` endpoint answers with.
use serde::{Deserialize, Serialize};

/// `{ "error": code, "message": words, "field": name-if-any }`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorBody {
    /// Stable machine-readable code, e.g. `validation`, `not_found`, `unauthorized`.
    pub error: String,
    /// Human-readable explanation.
    pub message: String,
    /// The offending field as a JSON path (`activities[2].duration_s`), when one is to blame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}
