//! `/api/v1/robot/*`: the robot protocol (SPEC §5), authenticated with robot tokens only.
//! The plan (`GET /robot/plan`) is added by the plan feature.
pub mod heartbeat;
pub mod plan;
pub mod sessions;

use axum::Router;
use axum::routing::{get, post};

use crate::state::AppState;

pub use sessions::validate_log;

/// Robot routes, relative to `/api/v1/robot`.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/sessions", post(sessions::upload_session))
        .route("/heartbeat", post(heartbeat::post_heartbeat))
        .route("/plan", get(plan::get_plan))
        .route("/rank", post(plan::post_rank))
        .route("/me", get(heartbeat::get_robot_me))
}
