//! `POST /robot/sessions`: a robot uploads a session log (SPEC §5). A thin adapter over
//! [`crate::service::sessions::upload`]: 201 stored, 200 already stored (idempotent on
//! `session_id`).
use axum::extract::State;
use axum::http::StatusCode;
use protocol::{SessionLog, SessionReceipt};

use crate::auth::RobotAuth;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::service::PatientGuard;
use crate::service::sessions::{self as service, Upload};
use crate::state::AppState;

pub use crate::service::sessions::validate_log;

#[utoipa::path(post, path = "/api/v1/robot/sessions", tag = "robot",
    request_body(content = serde_json::Value, description = "protocol::SessionLog"),
    responses(
        (status = 201, description = "stored: {session_id, created: true}"),
        (status = 200, description = "already stored (idempotent): {session_id, created: false}"),
        (status = 400, description = "malformed; `field` names the JSON path"),
        (status = 401), (status = 403),
        (status = 409, description = "the session id belongs to another patient"),
        (status = 413),
        (status = 422, description = "a value is not acceptable (also: starts over an hour past the server's clock); `field` names the JSON path")))]
pub async fn upload_session(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    ApiJson(log): ApiJson<SessionLog>,
) -> Result<(StatusCode, ApiJson<SessionReceipt>)> {
    let guard = PatientGuard::robot(&robot);
    let outcome = service::upload(&state.db, &guard, &log).await?;
    if outcome == Upload::Stored {
        state.jobs.wake();
    }
    let created = outcome == Upload::Stored;
    let status = if created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((
        status,
        ApiJson(SessionReceipt {
            session_id: log.session_id,
            created,
        }),
    ))
}
