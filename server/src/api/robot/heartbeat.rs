//! `POST /robot/heartbeat` and `GET /robot/me`.
use axum::extract::State;
use protocol::Heartbeat;
use serde::Serialize;

use crate::auth::RobotAuth;
use crate::domain::{PatientId, RobotId, Timestamp};
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::robots;
use crate::state::AppState;

/// What a robot learns about itself.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RobotMe {
    pub robot_id: RobotId,
    pub patient_id: PatientId,
    pub name: String,
    pub last_seen_at: Option<Timestamp>,
}

/// Records the agent's version, the plan version it runs and its outbox size.
#[utoipa::path(post, path = "/api/v1/robot/heartbeat", tag = "robot",
    responses((status = 200, body = RobotMe, description = "robot token only"), (status = 401), (status = 403)))]
pub async fn post_heartbeat(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    ApiJson(beat): ApiJson<Heartbeat>,
) -> Result<ApiJson<RobotMe>> {
    let mut conn = state.db.acquire().await?;
    let robot = robots::heartbeat(&mut conn, &state.caches, &robot, &beat).await?;
    Ok(ApiJson(RobotMe {
        robot_id: robot.id,
        patient_id: robot.patient_id,
        name: robot.name,
        last_seen_at: robot.last_seen_at,
    }))
}

#[utoipa::path(get, path = "/api/v1/robot/me", tag = "robot",
    responses((status = 200, body = RobotMe, description = "robot token only"), (status = 401)))]
pub async fn get_robot_me(RobotAuth(robot): RobotAuth) -> ApiJson<RobotMe> {
    ApiJson(RobotMe {
        robot_id: robot.id,
        patient_id: robot.patient_id,
        name: robot.name,
        last_seen_at: robot.last_seen_at,
    })
}
