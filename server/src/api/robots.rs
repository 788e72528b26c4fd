//! Robots: admins register them to a patient (the token is shown once) and revoke them; the
//! patient's linked staff see them. Thin adapters over [`crate::service::robots`].
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::Deserialize;

use super::StaffPatient;
use crate::auth::Staff;
use crate::db::robots::Robot;
use crate::domain::{PatientId, RobotId};
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::robots::{self as service, RegisteredRobot};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/patients/{patient_id}/robots",
            get(list_patient_robots).post(register_robot),
        )
        .route("/api/v1/robots", get(list_robots))
        .route("/api/v1/robots/{robot_id}", get(get_robot))
        .route("/api/v1/robots/{robot_id}/revoke", post(revoke_robot))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/robots", tag = "robots", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [Robot]), (status = 404)))]
pub async fn list_patient_robots(mut p: StaffPatient) -> Result<ApiJson<Vec<Robot>>> {
    Ok(ApiJson(service::list(&mut p.conn, &p.guard).await?))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RegisterRobot {
    pub name: String,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/robots", tag = "robots", params(("patient_id" = crate::domain::PatientId, Path)), request_body = RegisterRobot,
    responses((status = 201, body = RegisteredRobot, description = "admins only"), (status = 403), (status = 404),
        (status = 409, description = "the patient is archived"), (status = 422)))]
pub async fn register_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
    ApiJson(req): ApiJson<RegisterRobot>,
) -> Result<(StatusCode, ApiJson<RegisteredRobot>)> {
    let registered = service::register(&state.db, &user, patient_id, &req.name).await?;
    Ok((StatusCode::CREATED, ApiJson(registered)))
}

#[utoipa::path(get, path = "/api/v1/robots", tag = "robots",
    responses((status = 200, body = [Robot], description = "admins only"), (status = 403)))]
pub async fn list_robots(
    State(state): State<AppState>,
    Staff(user): Staff,
) -> Result<ApiJson<Vec<Robot>>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::list_all(&mut conn, &user).await?))
}

#[utoipa::path(get, path = "/api/v1/robots/{robot_id}", tag = "robots", params(("robot_id" = crate::domain::RobotId, Path)),
    responses((status = 200, body = Robot), (status = 404)))]
pub async fn get_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(robot_id): ApiPath<RobotId>,
) -> Result<ApiJson<Robot>> {
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(service::get(&mut conn, &user, robot_id).await?))
}

#[utoipa::path(post, path = "/api/v1/robots/{robot_id}/revoke", tag = "robots", params(("robot_id" = crate::domain::RobotId, Path)),
    responses((status = 200, body = Robot, description = "admins only; the token stops working at once"), (status = 403), (status = 404)))]
pub async fn revoke_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(robot_id): ApiPath<RobotId>,
) -> Result<ApiJson<Robot>> {
    Ok(ApiJson(service::revoke(&state.db, &user, robot_id).await?))
}
