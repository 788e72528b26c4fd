//! `/api/v1/robot/*`: the robot protocol (SPEC §5), authenticated with robot tokens only.
//! The plan (`GET /robot/plan`) is added by the plan feature.
pub mod heartbeat;
pub mod plan;
pub mod sessions;

use axum::Router;
use axum::routing::{get, post};

use crate::state::AppState;

pub use sessions::validate_log;

/// Robot routes (whole paths, see `api::router`).
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/robot/sessions", post(sessions::upload_session))
        .route("/api/v1/robot/heartbeat", post(heartbeat::post_heartbeat))
        .route("/api/v1/robot/plan", get(plan::get_plan))
        .route("/api/v1/robot/rank", post(plan::post_rank))
        .route("/api/v1/robot/me", get(heartbeat::get_robot_me))
}
