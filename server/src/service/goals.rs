//! Goals: a therapist's specification for a patient. Every edit or status change appends a
//! version; old versions stay readable. Linked therapists edit; linked caregivers read.
use serde::Deserialize;
use sqlx::{SqliteConnection, SqlitePool};
use time::Date;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::users::User;
use crate::domain::{Action, Entity, GoalId, GoalSettings, GoalStatus, PatientId, Steering};
use crate::error::{ApiError, Result};

/// A new goal.
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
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
    /// How the advice weighs in the robot's rankings; default `advised_first`.
    #[serde(default)]
    #[schema(value_type = Option<Steering>)]
    pub steering: Option<String>,
}

/// Changes to a goal (a new version); absent fields keep their value.
#[derive(Debug, Default, Deserialize, utoipa::ToSchema)]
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
    /// `advised_first` or `preference`.
    #[serde(default)]
    #[schema(value_type = Option<Steering>)]
    pub steering: Option<String>,
}

/// The steering asked for, or `default` when none was (422 naming `steering` if unknown).
fn steering(asked: Option<&str>, default: Steering) -> Result<Steering> {
    asked.map_or(Ok(default), |s| {
        Steering::parse(s.trim()).map_err(|m| ApiError::invalid("steering", m))
    })
}

fn parse_date(field: &str, s: &str) -> Result<Date> {
    let fmt = time::macros::format_description!("[year]-[month]-[day]");
    Date::parse(s, fmt).map_err(|_| ApiError::invalid(field, "date must be YYYY-MM-DD"))
}

fn check(s: GoalSettings) -> Result<GoalSettings> {
    GoalSettings::parse(s).map_err(|(field, msg)| ApiError::invalid(field, msg))
}

/// The goal, if it belongs to the guarded patient (else 404).
async fn goal_of(conn: &mut SqliteConnection, patient: PatientId, id: GoalId) -> Result<Goal> {
    db::goals::get(conn, id)
        .await?
        .filter(|g| g.patient_id == patient)
        .ok_or(ApiError::NotFound)
}

/// The patient's goals with their current versions.
pub async fn list(conn: &mut SqliteConnection, guard: &PatientGuard) -> Result<Vec<Goal>> {
    guard
        .read(
            conn,
            PatientAction::ReadClinical,
            Action::List,
            Entity::Goal,
            None,
        )
        .await?;
    Ok(db::goals::list_for_patient(conn, guard.patient_id()).await?)
}

/// One goal.
pub async fn get(conn: &mut SqliteConnection, guard: &PatientGuard, id: GoalId) -> Result<Goal> {
    guard.allow(PatientAction::ReadClinical)?;
    let goal = goal_of(conn, guard.patient_id(), id).await?;
    guard
        .audit(conn, Action::Read, Entity::Goal, Some(id.to_string()))
        .await?;
    Ok(goal)
}

/// Every version of a goal, oldest first.
pub async fn versions(
    conn: &mut SqliteConnection,
    guard: &PatientGuard,
    id: GoalId,
) -> Result<Vec<GoalVersion>> {
    guard.allow(PatientAction::ReadClinical)?;
    goal_of(conn, guard.patient_id(), id).await?;
    guard
        .audit(
            conn,
            Action::ReadVersions,
            Entity::Goal,
            Some(id.to_string()),
        )
        .await?;
    Ok(db::goals::list_versions(conn, id).await?)
}

/// One version of a goal.
pub async fn version(
    conn: &mut SqliteConnection,
    guard: &PatientGuard,
    id: GoalId,
    version: i64,
) -> Result<GoalVersion> {
    guard.allow(PatientAction::ReadClinical)?;
    goal_of(conn, guard.patient_id(), id).await?;
    guard
        .audit(
            conn,
            Action::ReadVersion,
            Entity::Goal,
            Some(id.to_string()),
        )
        .await?;
    db::goals::get_version(conn, id, version)
        .await?
        .ok_or(ApiError::NotFound)
}

/// Adds a goal at version 1 (linked therapists).
pub async fn create(
    pool: &SqlitePool,
    caller: &User,
    patient: PatientId,
    req: CreateGoal,
) -> Result<Goal> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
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
        steering: steering(req.steering.as_deref(), Steering::default())?,
    })?;
    let status = req.status.unwrap_or(GoalStatus::Active);
    let id = db::goals::insert(&mut tx, patient, &set.key, &settings, status, caller.id).await?;
    guard
        .audit(&mut tx, Action::Create, Entity::Goal, Some(id.to_string()))
        .await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    tx.commit().await?;
    Ok(goal)
}

/// Edits a goal: a new version (linked therapists).
pub async fn update(
    pool: &SqlitePool,
    caller: &User,
    patient: PatientId,
    id: GoalId,
    req: UpdateGoal,
) -> Result<Goal> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
    let goal = goal_of(&mut tx, patient, id).await?;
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
        steering: steering(req.steering.as_deref(), old.steering)?,
    })?;
    db::goals::add_version(&mut tx, id, &settings, goal.status, caller.id).await?;
    guard
        .audit(&mut tx, Action::Update, Entity::Goal, Some(id.to_string()))
        .await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    tx.commit().await?;
    Ok(goal)
}

/// Changes a goal's status: a new version unless it already has it (linked therapists).
pub async fn set_status(
    pool: &SqlitePool,
    caller: &User,
    patient: PatientId,
    id: GoalId,
    status: GoalStatus,
) -> Result<Goal> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    if goal.status != status {
        let settings = goal.current.settings()?;
        db::goals::add_version(&mut tx, id, &settings, status, caller.id).await?;
        guard
            .audit(
                &mut tx,
                Action::UpdateStatus,
                Entity::Goal,
                Some(id.to_string()),
            )
            .await?;
    }
    let goal = goal_of(&mut tx, patient, id).await?;
    tx.commit().await?;
    Ok(goal)
}
