//! `/patients/{patient_id}/goals`: therapist goal specifications and their versions. Thin
//! adapters over [`crate::service::goals`].
use axum::Router;
use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::Deserialize;

use super::StaffPatient;
use crate::auth::Staff;
use crate::db::goals::Goal;
use crate::domain::{GoalId, GoalStatus, PatientId};
use crate::error::Result;
use crate::extract::{ApiJson, ApiPath};
use crate::service::goals::{self as service, Absent, CreateGoal, Saved, UpdateGoal, VersionView};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/api/v1/patients/{patient_id}/goals",
            get(list_goals).post(create_goal),
        )
        .route(
            "/api/v1/patients/{patient_id}/goals/{goal_id}",
            get(get_goal).patch(update_goal),
        )
        .route(
            "/api/v1/patients/{patient_id}/goals/{goal_id}/status",
            post(set_goal_status),
        )
        .route(
            "/api/v1/patients/{patient_id}/goals/{goal_id}/versions",
            get(list_goal_versions),
        )
        .route(
            "/api/v1/patients/{patient_id}/goals/{goal_id}/versions/{version}",
            get(get_goal_version),
        )
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path)),
    responses((status = 200, body = [Goal]), (status = 403), (status = 404)))]
pub async fn list_goals(mut p: StaffPatient) -> Result<ApiJson<Vec<Goal>>> {
    Ok(ApiJson(service::list(&mut p.conn, &p.guard).await?))
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/goals", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path)), request_body = CreateGoal,
    responses((status = 201, body = Goal, description = "linked therapists only"), (status = 200, body = Goal, description = "the `submission_key` was used before: nothing created; the goal that key created"), (status = 403), (status = 404), (status = 409, description = "another active goal of the patient uses the advice set (`field: advice_set`, the message names it; send `confirm_duplicate: true` to add a second), or the patient is archived"), (status = 422, description = "a field is out of range; `field` names the first in the form's order")))]
pub async fn create_goal(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath(patient_id): ApiPath<PatientId>,
    ApiJson(req): ApiJson<CreateGoal>,
) -> Result<(StatusCode, ApiJson<Goal>)> {
    let (goal, saved) = service::create(&state.db, &user, patient_id, req, Absent::Default).await?;
    let status = match saved {
        Saved::Resubmitted => StatusCode::OK,
        _ => StatusCode::CREATED,
    };
    Ok((status, ApiJson(goal)))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path), ("goal_id" = crate::domain::GoalId, Path)),
    responses((status = 200, body = Goal), (status = 403), (status = 404)))]
pub async fn get_goal(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, GoalId)>,
) -> Result<ApiJson<Goal>> {
    Ok(ApiJson(service::get(&mut p.conn, &p.guard, path.1).await?))
}

#[utoipa::path(patch, path = "/api/v1/patients/{patient_id}/goals/{goal_id}", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path), ("goal_id" = crate::domain::GoalId, Path)), request_body = UpdateGoal,
    responses((status = 200, body = Goal, description = "a new version; an edit that changes nothing (or repeats a `submission_key`) makes none and answers the goal as it is; linked therapists only"), (status = 403), (status = 404), (status = 409, description = "the patient is archived"), (status = 422)))]
pub async fn update_goal(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath((patient_id, goal_id)): ApiPath<(PatientId, GoalId)>,
    ApiJson(req): ApiJson<UpdateGoal>,
) -> Result<ApiJson<Goal>> {
    let (goal, _) =
        service::update(&state.db, &user, patient_id, goal_id, req, Absent::Default).await?;
    Ok(ApiJson(goal))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetGoalStatus {
    pub status: GoalStatus,
    /// Make the goal active although another active goal uses its advice set.
    #[serde(default)]
    pub confirm_duplicate: bool,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/status", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path), ("goal_id" = crate::domain::GoalId, Path)), request_body = SetGoalStatus,
    responses((status = 200, body = Goal, description = "a new version; linked therapists only"), (status = 403), (status = 404), (status = 409, description = "making it active beside another active goal with its advice set (`field: advice_set`) without `confirm_duplicate`, or the patient is archived")))]
pub async fn set_goal_status(
    State(state): State<AppState>,
    Staff(user): Staff,
    ApiPath((patient_id, goal_id)): ApiPath<(PatientId, GoalId)>,
    ApiJson(req): ApiJson<SetGoalStatus>,
) -> Result<ApiJson<Goal>> {
    Ok(ApiJson(
        service::set_status(
            &state.db,
            &user,
            patient_id,
            goal_id,
            req.status,
            req.confirm_duplicate,
        )
        .await?,
    ))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/versions", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path), ("goal_id" = crate::domain::GoalId, Path)),
    responses((status = 200, body = [VersionView], description = "oldest first, each with `saved_by` (the author's name) and `created_at`"), (status = 403), (status = 404)))]
pub async fn list_goal_versions(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, GoalId)>,
) -> Result<ApiJson<Vec<VersionView>>> {
    Ok(ApiJson(
        service::versions(&mut p.conn, &p.guard, path.1).await?,
    ))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/versions/{version}", tag = "goals", params(("patient_id" = crate::domain::PatientId, Path), ("goal_id" = crate::domain::GoalId, Path), ("version" = i64, Path)),
    responses((status = 200, body = VersionView), (status = 403), (status = 404)))]
pub async fn get_goal_version(
    mut p: StaffPatient,
    ApiPath(path): ApiPath<(PatientId, GoalId, i64)>,
) -> Result<ApiJson<VersionView>> {
    Ok(ApiJson(
        service::version(&mut p.conn, &p.guard, path.1, path.2).await?,
    ))
}
