//! Goals: a therapist's specification for a patient. Every edit or status change that changes
//! something appends a version; old versions stay readable and name who saved them. Linked
//! therapists edit; linked caregivers read.
//!
//! Two guards against duplicates: a request may carry a one-time submission key (every form
//! does), and a second submission with that key saves nothing and answers with what the first
//! saved; and a second *active* goal with an advice set already in use needs the caller's
//! explicit `confirm_duplicate`.
use serde::{Deserialize, Serialize};
use sqlx::{AnyConnection, AnyPool};
use time::Date;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::cache::generation;
use crate::db;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::users::User;
use crate::domain::{
    Action, Entity, GoalDraft, GoalId, GoalSettings, GoalStatus, PatientId, Steering, SubmissionKey,
};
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
    /// Add an active goal although another active goal of the patient uses the same advice set
    /// (without it: 409 naming `advice_set` and that goal).
    #[serde(default)]
    pub confirm_duplicate: bool,
    /// A one-time key chosen by the client: a second request with the same key creates nothing
    /// and answers 200 with the goal the first created.
    #[serde(default)]
    pub submission_key: Option<SubmissionKey>,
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
    /// A one-time key: a second request with the same key changes nothing and answers with the
    /// goal as it is.
    #[serde(default)]
    pub submission_key: Option<SubmissionKey>,
}

/// How a request's absent fields are filled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Absent {
    /// The API: the documented defaults when creating, the current value when editing.
    Default,
    /// A form, which shows every field: one left empty is an error, never a silent value.
    Required,
}

/// What a save did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Saved {
    Created,
    /// A new version.
    Versioned,
    /// The request asked for what the goal already is: no version.
    Unchanged,
    /// The submission key was used before: nothing saved this time.
    Resubmitted,
}

/// Why a goal request saved nothing.
#[derive(Debug)]
pub enum GoalError {
    /// `problems`: fields to correct with their messages, one per field, in form order.
    /// `duplicate`: the active goal that already uses the advice set (a confirmation is missing).
    Refused {
        problems: Vec<(String, String)>,
        duplicate: Option<Box<Goal>>,
    },
    /// Not found, forbidden, archived, storage.
    Api(ApiError),
}

impl From<ApiError> for GoalError {
    fn from(e: ApiError) -> Self {
        GoalError::Api(e)
    }
}

impl From<sqlx::Error> for GoalError {
    fn from(e: sqlx::Error) -> Self {
        GoalError::Api(e.into())
    }
}

impl From<anyhow::Error> for GoalError {
    fn from(e: anyhow::Error) -> Self {
        GoalError::Api(e.into())
    }
}

/// The API names the first problem (422), or else the clash (409).
impl From<GoalError> for ApiError {
    fn from(e: GoalError) -> Self {
        match e {
            GoalError::Api(e) => e,
            GoalError::Refused {
                problems,
                duplicate,
            } => match (problems.into_iter().next(), duplicate) {
                (Some((field, message)), _) => ApiError::invalid(field, message),
                (None, Some(goal)) => ApiError::Conflict {
                    message: format!(
                        "active goal {} (since {}) already uses advice set {}; send \"confirm_duplicate\": true to add another",
                        goal.id, goal.current.start_date, goal.advice_set
                    ),
                    field: Some("advice_set".into()),
                },
                (None, None) => ApiError::invalid("advice_set", "refused"),
            },
        }
    }
}

/// A goal view of a version: its settings, who saved it and when.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct VersionView {
    #[serde(flatten)]
    pub version: GoalVersion,
    /// Display name of the staff member who saved it.
    pub saved_by: String,
}

/// The form's order of fields: problems are listed (and the API names the first) in it.
const FIELD_ORDER: [&str; 8] = [
    "advice_set",
    "advice_text",
    "sessions_per_day",
    "priority",
    "session_length_s",
    "break_time_s",
    "start_date",
    "end_date",
];

/// Adds `more` for the fields `problems` does not name yet (the first message for a field is
/// the most specific: "not a date" before "required"), then puts them in form order.
pub fn add_problems(
    problems: &mut Vec<(String, String)>,
    more: impl IntoIterator<Item = (String, String)>,
) {
    for (field, message) in more {
        if !problems.iter().any(|(f, _)| *f == field) {
            problems.push((field, message));
        }
    }
    let rank = |f: &str| {
        FIELD_ORDER
            .iter()
            .position(|x| *x == f)
            .unwrap_or(FIELD_ORDER.len())
    };
    problems.sort_by_key(|(f, _)| rank(f));
}

/// A request's fields, whichever request it came in.
struct Fields {
    advice_text: Option<String>,
    sessions_per_day: Option<i64>,
    session_length_s: Option<f64>,
    break_time_s: Option<f64>,
    start_date: Option<String>,
    end_date: Option<String>,
    clear_end_date: bool,
    priority: Option<i64>,
    steering: Option<String>,
}

/// `value`, or with [`Absent::Default`] `base` in its place.
fn fill<T>(value: Option<T>, base: T, absent: Absent) -> Option<T> {
    match absent {
        Absent::Default => Some(value.unwrap_or(base)),
        Absent::Required => value,
    }
}

/// The settings `f` asks for over `base` (the defaults, or the current version), or every
/// problem with them.
fn resolve(
    f: Fields,
    base: GoalSettings,
    absent: Absent,
) -> Result<GoalSettings, Vec<(String, String)>> {
    let mut problems = vec![];
    let mut date = |field: &str, s: Option<String>| match s.as_deref().map(parse_date) {
        Some(Ok(d)) => Some(d),
        Some(Err(message)) => {
            problems.push((field.to_string(), message.to_string()));
            None
        }
        None => None,
    };
    let start_date = date("start_date", f.start_date);
    let end_date = date("end_date", f.end_date);
    // Left out, the steering stays (or is the default); an unknown one is a problem.
    let steering = match f.steering.as_deref().map(|s| Steering::parse(s.trim())) {
        Some(Ok(s)) => s,
        Some(Err(message)) => {
            problems.push(("steering".to_string(), message));
            base.steering
        }
        None => base.steering,
    };
    let draft = GoalDraft {
        // Left out, the advice text is the advice set's (or the current) one, as the form says.
        advice_text: Some(f.advice_text.unwrap_or(base.advice_text)),
        sessions_per_day: fill(f.sessions_per_day, base.sessions_per_day, absent),
        session_length_s: fill(f.session_length_s, base.session_length_s, absent),
        break_time_s: fill(f.break_time_s, base.break_time_s, absent),
        start_date: fill(start_date, base.start_date, absent),
        end_date: match (end_date, f.clear_end_date) {
            (Some(d), _) => Some(d),
            (None, true) => None,
            (None, false) => base.end_date,
        },
        priority: fill(f.priority, base.priority, absent),
        steering,
    };
    match draft.check() {
        Ok(settings) if problems.is_empty() => Ok(settings),
        Ok(_) => Err(problems),
        Err(more) => {
            add_problems(
                &mut problems,
                more.into_iter().map(|(f, m)| (f.to_string(), m)),
            );
            Err(problems)
        }
    }
}

fn parse_date(s: &str) -> Result<Date, &'static str> {
    let fmt = time::macros::format_description!("[year]-[month]-[day]");
    Date::parse(s.trim(), fmt).map_err(|_| "date must be YYYY-MM-DD")
}

/// The goal, if it belongs to the guarded patient (else 404).
async fn goal_of(conn: &mut AnyConnection, patient: PatientId, id: GoalId) -> Result<Goal> {
    db::goals::get(conn, id)
        .await?
        .filter(|g| g.patient_id == patient)
        .ok_or(ApiError::NotFound)
}

/// The patient's goals with their current versions.
pub async fn list(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Vec<Goal>> {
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
pub async fn get(conn: &mut AnyConnection, guard: &PatientGuard, id: GoalId) -> Result<Goal> {
    guard.allow(PatientAction::ReadClinical)?;
    let goal = goal_of(conn, guard.patient_id(), id).await?;
    guard
        .audit(conn, Action::Read, Entity::Goal, Some(id.to_string()))
        .await?;
    Ok(goal)
}

/// Every version of a goal, oldest first, with who saved it.
pub async fn versions(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    id: GoalId,
) -> Result<Vec<VersionView>> {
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
    Ok(db::goals::list_versions_by(conn, id)
        .await?
        .into_iter()
        .map(view)
        .collect())
}

fn view(v: db::goals::AuthoredVersion) -> VersionView {
    VersionView {
        version: v.version,
        saved_by: v.saved_by,
    }
}

/// One version of a goal, with who saved it.
pub async fn version(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    id: GoalId,
    version: i64,
) -> Result<VersionView> {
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
    db::goals::list_versions_by(conn, id)
        .await?
        .into_iter()
        .find(|v| v.version.version == version)
        .map(view)
        .ok_or(ApiError::NotFound)
}

/// What a submission key saved before, as the goal to show again (`None`: a fresh key). A key
/// used for another patient or goal is refused.
async fn resubmitted(
    conn: &mut AnyConnection,
    caller: &User,
    patient: PatientId,
    goal: Option<GoalId>,
    key: Option<SubmissionKey>,
) -> Result<Option<Goal>, GoalError> {
    let Some(key) = key else { return Ok(None) };
    let Some(before) = db::submissions::find(conn, caller.id, key).await? else {
        return Ok(None);
    };
    if before.patient_id != patient || goal.is_some_and(|g| g != before.goal_id) {
        return Err(GoalError::Refused {
            problems: vec![(
                "submission_key".into(),
                "this form was already submitted for another goal; open the form again".into(),
            )],
            duplicate: None,
        });
    }
    Ok(Some(goal_of(conn, patient, before.goal_id).await?))
}

/// Stores what a key's first submission saved.
async fn remember(
    conn: &mut AnyConnection,
    caller: &User,
    key: Option<SubmissionKey>,
    goal: &Goal,
) -> Result<()> {
    if let Some(key) = key {
        let saved = db::submissions::Submitted {
            patient_id: goal.patient_id,
            goal_id: goal.id,
            goal_version: goal.current_version,
        };
        db::submissions::record(conn, caller.id, key, &saved).await?;
    }
    Ok(())
}

/// Another active goal of the patient with the advice set, unless `confirmed` (or the goal will
/// not be active).
async fn duplicate_of(
    conn: &mut AnyConnection,
    patient: PatientId,
    advice_set: &str,
    except: Option<GoalId>,
    status: GoalStatus,
    confirmed: bool,
) -> Result<Option<Box<Goal>>> {
    if confirmed || status != GoalStatus::Active {
        return Ok(None);
    }
    Ok(db::goals::list_for_patient(conn, patient)
        .await?
        .into_iter()
        .find(|g| {
            g.status == GoalStatus::Active && g.advice_set == advice_set && Some(g.id) != except
        })
        .map(Box::new))
}

/// Adds a goal at version 1 (linked therapists).
pub async fn create(
    pool: &AnyPool,
    caller: &User,
    patient: PatientId,
    req: CreateGoal,
    absent: Absent,
) -> Result<(Goal, Saved), GoalError> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
    if let Some(goal) = resubmitted(&mut tx, caller, patient, None, req.submission_key).await? {
        return Ok((goal, Saved::Resubmitted));
    }
    let set = db::advice_sets::get(&mut tx, &req.advice_set).await?;
    let status = req.status.unwrap_or(GoalStatus::Active);
    let base = GoalSettings {
        // Without a set there is no text to fall back on; the request is refused for the set.
        advice_text: set
            .as_ref()
            .map_or_else(|| "-".into(), |s| s.advice_text.clone()),
        sessions_per_day: 1,
        session_length_s: 600.0,
        break_time_s: 300.0,
        start_date: time::OffsetDateTime::now_utc().date(),
        end_date: None,
        priority: 0,
        steering: Steering::default(),
    };
    let fields = Fields {
        advice_text: req.advice_text,
        sessions_per_day: req.sessions_per_day,
        session_length_s: req.session_length_s,
        break_time_s: req.break_time_s,
        start_date: req.start_date,
        end_date: req.end_date,
        clear_end_date: false,
        priority: req.priority,
        steering: req.steering,
    };
    let (settings, mut problems) = match resolve(fields, base, absent) {
        Ok(s) => (Some(s), vec![]),
        Err(p) => (None, p),
    };
    if set.is_none() {
        add_problems(
            &mut problems,
            [("advice_set".into(), "no such advice set".into())],
        );
    }
    let duplicate = duplicate_of(
        &mut tx,
        patient,
        &req.advice_set,
        None,
        status,
        req.confirm_duplicate,
    )
    .await?;
    let clean = problems.is_empty() && duplicate.is_none();
    let (true, Some(settings), Some(set)) = (clean, settings, set) else {
        return Err(GoalError::Refused {
            problems,
            duplicate,
        });
    };
    let id = db::goals::insert(&mut tx, patient, &set.key, &settings, status, caller.id).await?;
    guard
        .audit(&mut tx, Action::Create, Entity::Goal, Some(id.to_string()))
        .await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    remember(&mut tx, caller, req.submission_key, &goal).await?;
    generation::commit_patient(tx, patient).await?;
    Ok((goal, Saved::Created))
}

/// Edits a goal: a new version, unless nothing changes (linked therapists).
pub async fn update(
    pool: &AnyPool,
    caller: &User,
    patient: PatientId,
    id: GoalId,
    req: UpdateGoal,
    absent: Absent,
) -> Result<(Goal, Saved), GoalError> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
    if let Some(goal) = resubmitted(&mut tx, caller, patient, Some(id), req.submission_key).await? {
        return Ok((goal, Saved::Resubmitted));
    }
    let goal = goal_of(&mut tx, patient, id).await?;
    let old = goal.current.settings()?;
    let fields = Fields {
        advice_text: req.advice_text,
        sessions_per_day: req.sessions_per_day,
        session_length_s: req.session_length_s,
        break_time_s: req.break_time_s,
        start_date: req.start_date,
        end_date: req.end_date,
        clear_end_date: req.clear_end_date,
        priority: req.priority,
        steering: req.steering,
    };
    let settings = resolve(fields, old.clone(), absent).map_err(|problems| GoalError::Refused {
        problems,
        duplicate: None,
    })?;
    if settings == old {
        return Ok((goal, Saved::Unchanged));
    }
    db::goals::add_version(&mut tx, id, &settings, goal.status, caller.id).await?;
    guard
        .audit(&mut tx, Action::Update, Entity::Goal, Some(id.to_string()))
        .await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    remember(&mut tx, caller, req.submission_key, &goal).await?;
    generation::commit_patient(tx, patient).await?;
    Ok((goal, Saved::Versioned))
}

/// Changes a goal's status: a new version unless it already has it (linked therapists). Making
/// it active beside another active goal with its advice set needs `confirm_duplicate`.
pub async fn set_status(
    pool: &AnyPool,
    caller: &User,
    patient: PatientId,
    id: GoalId,
    status: GoalStatus,
    confirm_duplicate: bool,
) -> Result<Goal, GoalError> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::EditGoals).await?;
    guard.require_not_archived(&mut tx).await?;
    let goal = goal_of(&mut tx, patient, id).await?;
    if goal.status != status {
        let duplicate = duplicate_of(
            &mut tx,
            patient,
            &goal.advice_set,
            Some(id),
            status,
            confirm_duplicate,
        )
        .await?;
        if duplicate.is_some() {
            return Err(GoalError::Refused {
                problems: vec![],
                duplicate,
            });
        }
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
    generation::commit_patient(tx, patient).await?;
    Ok(goal)
}
