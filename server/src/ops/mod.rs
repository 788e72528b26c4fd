//! Operations: liveness and readiness probes, Prometheus metrics, request ids, the security
//! headers every page carries and the idle timeout of a connection. Nothing here knows about patients or goals.
pub mod health;
pub mod idle_timeout;
pub mod metrics;
pub mod openapi_errors;
pub mod recorder;
pub mod request_id;
pub mod security_headers;

use axum::Router;
use axum::routing::get;

use crate::state::AppState;

/// `/healthz`, `/readyz` and `/metrics` (at the root, beside the pages and `/api/v1`).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(health::healthz))
        .route("/readyz", get(health::readyz))
        .route("/metrics", get(metrics::get_metrics))
}
