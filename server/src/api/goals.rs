//! `/patients/{patient_id}/goals`: therapist goal specifications. Every edit or status change
//! appends a version; old versions stay readable. Linked therapists edit; linked caregivers read.
use axum::Router;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use serde::Deserialize;
use sqlx::SqliteConnection;
use time::Date;

use crate::auth::Staff;
use crate::auth::access::{PatientAction, authorize_patient};
use crate::db;
use crate::db::audit::Actor;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::users::User;
use crate::domain::{GoalSettings, GoalStatus};
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/patients/{patient_id}/goals",
            get(list_goals).post(create_goal),
        )
        .route(
            "/patients/{patient_id}/goals/{goal_id}",
            get(get_goal).patch(update_goal),
        )
        .route(
            "/patients/{patient_id}/goals/{goal_id}/status",
            post(set_goal_status),
        )
        .route(
            "/patients/{patient_id}/goals/{goal_id}/versions",
            get(list_goal_versions),
        )
        .route(
            "/patients/{patient_id}/goals/{goal_id}/versions/{version}",
            get(get_goal_version),
        )
}

fn parse_date(field: &str, s: &str) -> Result<Date> {
    let fmt = time::macros::format_description!("[year]-[month]-[day]");
    Date::parse(s, fmt).map_err(|_| ApiError::invalid(field, "date must be YYYY-MM-DD"))
}

fn check(s: GoalSettings) -> Result<GoalSettings> {
    GoalSettings::parse(s).map_err(|(field, msg)| ApiError::invalid(field, msg))
}

/// The goal, if it belongs to the patient (else 404).
async fn goal_of(conn: &mut SqliteConnection, patient_id: &str, goal_id: &str) -> Result<Goal> {
    db::goals::get(conn, goal_id)
        .await?
        .filter(|g| g.patient_id == patient_id)
        .ok_or(ApiError::NotFound)
}

async fn audit(
    conn: &mut SqliteConnection,
    user: &User,
    action: &str,
    patient_id: &str,
    goal_id: Option<&str>,
) -> Result<()> {
    db::audit::record(
        conn,
        Actor::User(&user.id),
        action,
        Some(patient_id),
        "goal",
        goal_id,
    )
    .await?;
    Ok(())
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals", tag = "goals",
    responses((status = 200, body = [Goal]), (status = 403), (status = 404)))]
pub async fn list_goals(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<Vec<Goal>>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    audit(&mut conn, &user, "list", &patient_id, None).await?;
    Ok(ApiJson(
        db::goals::list_for_patient(&mut conn, &patient_id).await?,
    ))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateGoal {
    /// Advice set key; fixed for the life of the goal.
    pub advice_set: String,
    /// Default: the advice set's text.
    #[serde(default)]
    pub advice_text: Option<String>,
    /// 1-10; default 1.
    #[serde(default)]
    pub sessions_per_day: Option<i64>,
    /// 60-3600; default 600.
    #[serde(default)]
    pub session_length_s: Option<f64>,
    /// Below the session length; default 300.
    #[serde(default)]
    pub break_time_s: Option<f64>,
    /// `YYYY-MM-DD`; default today (UTC).
    #[serde(default)]
    pub start_date: Option<String>,
    #[serde(default)]
    pub end_date: Option<String>,
    /// 0-100, larger is more important (decides today's goal); default 0.
    #[serde(default)]
    pub priority: Option<i64>,
    /// Default `active`.
    #[serde(default)]
    pub status: Option<GoalStatus>,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/goals", tag = "goals", request_body = CreateGoal,
    responses((status = 201, body = Goal, description = "linked therapists only"), (status = 403), (status = 404), (status = 422)))]
pub async fn create_goal(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
    ApiJson(req): ApiJson<CreateGoal>,
) -> Result<(StatusCode, ApiJson<Goal>)> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditGoals).await?;
    let set = db::advice_sets::get(&mut tx, &req.advice_set)
        .await?
        .ok_or_else(|| ApiError::invalid("advice_set", "no such advice set"))?;
    let settings = check(GoalSettings {
        advice_text: req.advice_text.unwrap_or(set.advice_text),
        sessions_per_day: req.sessions_per_day.unwrap_or(1),
        session_length_s: req.session_length_s.unwrap_or(600.0),
        break_time_s: req.break_time_s.unwrap_or(300.0),
        start_date: match &req.start_date {
            Some(d) => parse_date("start_date", d)?,
            None => time::OffsetDateTime::now_utc().date(),
        },
        end_date: req
            .end_date
            .as_deref()
            .map(|d| parse_date("end_date", d))
            .transpose()?,
        priority: req.priority.unwrap_or(0),
    })?;
    let status = req.status.unwrap_or(GoalStatus::Active);
    let id = db::goals::insert(&mut tx, &patient_id, &set.key, &settings, status, &user.id).await?;
    audit(&mut tx, &user, "create", &patient_id, Some(&id)).await?;
    let goal = goal_of(&mut tx, &patient_id, &id).await?;
    tx.commit().await?;
    Ok((StatusCode::CREATED, ApiJson(goal)))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}", tag = "goals",
    responses((status = 200, body = Goal), (status = 403), (status = 404)))]
pub async fn get_goal(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, goal_id)): Path<(String, String)>,
) -> Result<ApiJson<Goal>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    let goal = goal_of(&mut conn, &patient_id, &goal_id).await?;
    audit(&mut conn, &user, "read", &patient_id, Some(&goal_id)).await?;
    Ok(ApiJson(goal))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdateGoal {
    #[serde(default)]
    pub advice_text: Option<String>,
    #[serde(default)]
    pub sessions_per_day: Option<i64>,
    #[serde(default)]
    pub session_length_s: Option<f64>,
    #[serde(default)]
    pub break_time_s: Option<f64>,
    #[serde(default)]
    pub start_date: Option<String>,
    /// `YYYY-MM-DD`; send `clear_end_date: true` to remove it.
    #[serde(default)]
    pub end_date: Option<String>,
    #[serde(default)]
    pub clear_end_date: bool,
    #[serde(default)]
    pub priority: Option<i64>,
}

#[utoipa::path(patch, path = "/api/v1/patients/{patient_id}/goals/{goal_id}", tag = "goals", request_body = UpdateGoal,
    responses((status = 200, body = Goal, description = "a new version; linked therapists only"), (status = 403), (status = 404), (status = 422)))]
pub async fn update_goal(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, goal_id)): Path<(String, String)>,
    ApiJson(req): ApiJson<UpdateGoal>,
) -> Result<ApiJson<Goal>> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditGoals).await?;
    let goal = goal_of(&mut tx, &patient_id, &goal_id).await?;
    let old = goal.current.settings()?;
    let settings = check(GoalSettings {
        advice_text: req.advice_text.unwrap_or(old.advice_text),
        sessions_per_day: req.sessions_per_day.unwrap_or(old.sessions_per_day),
        session_length_s: req.session_length_s.unwrap_or(old.session_length_s),
        break_time_s: req.break_time_s.unwrap_or(old.break_time_s),
        start_date: match &req.start_date {
            Some(d) => parse_date("start_date", d)?,
            None => old.start_date,
        },
        end_date: match (&req.end_date, req.clear_end_date) {
            (Some(d), _) => Some(parse_date("end_date", d)?),
            (None, true) => None,
            (None, false) => old.end_date,
        },
        priority: req.priority.unwrap_or(old.priority),
    })?;
    let status = GoalStatus::parse(&goal.status).map_err(anyhow::Error::msg)?;
    db::goals::add_version(&mut tx, &goal_id, &settings, status, &user.id).await?;
    audit(&mut tx, &user, "update", &patient_id, Some(&goal_id)).await?;
    let goal = goal_of(&mut tx, &patient_id, &goal_id).await?;
    tx.commit().await?;
    Ok(ApiJson(goal))
}

#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SetGoalStatus {
    pub status: GoalStatus,
}

#[utoipa::path(post, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/status", tag = "goals", request_body = SetGoalStatus,
    responses((status = 200, body = Goal, description = "a new version; linked therapists only"), (status = 403), (status = 404)))]
pub async fn set_goal_status(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, goal_id)): Path<(String, String)>,
    ApiJson(req): ApiJson<SetGoalStatus>,
) -> Result<ApiJson<Goal>> {
    let mut tx = db::begin_write(&state.db).await?;
    authorize_patient(&mut tx, &user, &patient_id, PatientAction::EditGoals).await?;
    let goal = goal_of(&mut tx, &patient_id, &goal_id).await?;
    if goal.status != req.status.as_str() {
        let settings = goal.current.settings()?;
        db::goals::add_version(&mut tx, &goal_id, &settings, req.status, &user.id).await?;
        audit(&mut tx, &user, "update_status", &patient_id, Some(&goal_id)).await?;
    }
    let goal = goal_of(&mut tx, &patient_id, &goal_id).await?;
    tx.commit().await?;
    Ok(ApiJson(goal))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/versions", tag = "goals",
    responses((status = 200, body = [GoalVersion]), (status = 403), (status = 404)))]
pub async fn list_goal_versions(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, goal_id)): Path<(String, String)>,
) -> Result<ApiJson<Vec<GoalVersion>>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    goal_of(&mut conn, &patient_id, &goal_id).await?;
    audit(
        &mut conn,
        &user,
        "read_versions",
        &patient_id,
        Some(&goal_id),
    )
    .await?;
    Ok(ApiJson(
        db::goals::list_versions(&mut conn, &goal_id).await?,
    ))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/goals/{goal_id}/versions/{version}", tag = "goals",
    responses((status = 200, body = GoalVersion), (status = 403), (status = 404)))]
pub async fn get_goal_version(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path((patient_id, goal_id, version)): Path<(String, String, i64)>,
) -> Result<ApiJson<GoalVersion>> {
    let mut conn = state.db.acquire().await?;
    authorize_patient(&mut conn, &user, &patient_id, PatientAction::ReadClinical).await?;
    goal_of(&mut conn, &patient_id, &goal_id).await?;
    audit(
        &mut conn,
        &user,
        "read_version",
        &patient_id,
        Some(&goal_id),
    )
    .await?;
    db::goals::get_version(&mut conn, &goal_id, version)
        .await?
        .map(ApiJson)
        .ok_or(ApiError::NotFound)
}
