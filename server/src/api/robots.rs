//! Robots: admins register them to a patient (the token is shown once) and revoke them; the
//! patient's linked staff see them and when they were last seen.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};

use crate::accounts;
use crate::auth::Staff;
use crate::auth::access::{PatientAction, authorize_patient, require_role};
use crate::db;
use crate::db::audit::Actor;
use crate::db::robots::Robot;
use crate::domain::Role;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/patients/{patient_id}/robots",
            get(list_patient_robots).post(register_robot),
        )
        .route("/robots", get(list_robots))
        .route("/robots/{robot_id}", get(get_robot))
        .route("/robots/{robot_id}/revoke", post(revoke_robot))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/robots", tag = "robots",
    responses((status = 200, body = [Robot]), (status = 404)))]
pub async fn list_patient_robots(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Vec<Robot>>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadRobots).await?;
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "list",
        Some(&patient_id),
        "robot",
        None,
    )
    .await?;
    Ok(ApiJson(
        db::robots::list_for_patient(&mut conn, &patient_id).await?,
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RegisterRobot {
    pub name: String,
}

/// The new robot and its token (shown this once).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RegisteredRobot {
    pub robot: Robot,
    pub token: String,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/robots", tag = "robots", request_body = RegisterRobot,
    responses((status = 201, body = RegisteredRobot, description = "admins only"), (status = 403), (status = 404),
        (status = 409, description = "the patient is archived"), (status = 422)))]
pub async fn register_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
    ApiJson(req): ApiJson<RegisterRobot>,
) -> Result<(StatusCode, ApiJson<RegisteredRobot>)> {
    let mut tx = db::begin_write(&state.db).await?;
    let patient =
        authorize_patient(&mut tx, &user, &patient_id, PatientAction::ManageRobots).await?;
    if patient.archived_at.is_some() {
        return Err(ApiError::Conflict {
            message: "the patient is archived".into(),
            field: None,
        });
    }
    let (robot, token) = accounts::register_robot(&mut tx, &patient_id, &req.name).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "register",
        Some(&patient_id),
        "robot",
        Some(&robot.id),
    )
    .await?;
    tx.commit().await?;
    Ok((
        StatusCode::CREATED,
        ApiJson(RegisteredRobot { robot, token }),
    ))
}

#[utoipa::path(get, path = "/api/v1/robots", tag = "robots",
    responses((status = 200, body = [Robot], description = "admins only"), (status = 403)))]
pub async fn list_robots(
    State(state): State<AppState>,
    Staff(user): Staff,
) -> Result<ApiJson<Vec<Robot>>> {
    require_role(&user, Role::Admin)?;
    let mut conn = state.db.acquire().await?;
    Ok(ApiJson(db::robots::list_all(&mut conn).await?))
}

async fn robot_for(
    conn: &mut sqlx::SqliteConnection,
    user: &db::users::User,
    robot_id: &str,
    action: PatientAction,
) -> Result<Robot> {
    let robot = db::robots::get(conn, robot_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    authorize_patient(conn, user, &robot.patient_id, action).await?;
    Ok(robot)
}

#[utoipa::path(get, path = "/api/v1/robots/{robot_id}", tag = "robots",
    responses((status = 200, body = Robot), (status = 404)))]
pub async fn get_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(robot_id): Path<String>,
) -> Result<ApiJson<Robot>> {
    let mut conn = state.db.acquire().await?;
    let robot = robot_for(&mut conn, &user, &robot_id, PatientAction::ReadRobots).await?;
    // A robot record says when someone at the patient's home last used it: audited like the
    // patient's robot list.
    db::audit::record(
        &mut conn,
        Actor::User(&user.id),
        "read",
        Some(&robot.patient_id),
        "robot",
        Some(&robot.id),
    )
    .await?;
    Ok(ApiJson(robot))
}

#[utoipa::path(post, path = "/api/v1/robots/{robot_id}/revoke", tag = "robots",
    responses((status = 200, body = Robot, description = "admins only; the token stops working at once"), (status = 403), (status = 404)))]
pub async fn revoke_robot(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(robot_id): Path<String>,
) -> Result<ApiJson<Robot>> {
    let mut tx = db::begin_write(&state.db).await?;
    let robot = robot_for(&mut tx, &user, &robot_id, PatientAction::ManageRobots).await?;
    db::robots::revoke(&mut tx, &robot_id).await?;
    db::audit::record(
        &mut tx,
        Actor::User(&user.id),
        "revoke",
        Some(&robot.patient_id),
        "robot",
        Some(&robot_id),
    )
    .await?;
    let robot = db::robots::get(&mut tx, &robot_id)
        .await?
        .ok_or(ApiError::NotFound)?;
    tx.commit().await?;
    Ok(ApiJson(robot))
}
