//! The goal editor: `/patients/{id}/goals/new`, `/patients/{id}/goals/{goal}` (current settings,
//! status, versions and the diff between any two) and `/patients/{id}/goals/{goal}/edit`.
//! Every read and write is a goals service call, as in the API, so validation messages are the
//! API's own (`domain::GoalSettings::parse`), shown beside the field they name.
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Errors, Nav, PagePath, field_error, open, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::auth::access::PatientAction;
use crate::auth::web::PageUser;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::patients::Patient;
use crate::domain::{GoalId, GoalStatus, PatientId};
use crate::service::goals::{self as service, CreateGoal, UpdateGoal};
use crate::service::{PatientGuard, catalogue, patients};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/patients/{patient_id}/goals/new",
            get(new_goal).post(create_goal),
        )
        .route("/patients/{patient_id}/goals/{goal_id}", get(show_goal))
        .route(
            "/patients/{patient_id}/goals/{goal_id}/edit",
            get(edit_goal).post(update_goal),
        )
        .route(
            "/patients/{patient_id}/goals/{goal_id}/status",
            post(set_goal_status),
        )
}

/// The goal form as typed (strings, so a bad value can be shown back with its message).
#[derive(Debug, Default, Deserialize)]
pub struct GoalForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    advice_set: String,
    #[serde(default)]
    advice_text: String,
    #[serde(default)]
    sessions_per_day: String,
    #[serde(default)]
    session_length_s: String,
    #[serde(default)]
    break_time_s: String,
    #[serde(default)]
    start_date: String,
    #[serde(default)]
    end_date: String,
    #[serde(default)]
    priority: String,
    #[serde(default)]
    steering: String,
}

impl GoalForm {
    fn from_version(advice_set: &str, v: &GoalVersion) -> GoalForm {
        GoalForm {
            csrf: String::new(),
            advice_set: advice_set.into(),
            advice_text: v.advice_text.clone(),
            sessions_per_day: v.sessions_per_day.to_string(),
            session_length_s: format!("{}", v.session_length_s),
            break_time_s: format!("{}", v.break_time_s),
            start_date: v.start_date.clone(),
            end_date: v.end_date.clone().unwrap_or_default(),
            priority: v.priority.to_string(),
            steering: v.steering.as_str().into(),
        }
    }
}

/// Parses the numeric fields (empty: the API's default); the ranges are the API's to check.
struct Numbers {
    sessions_per_day: Option<i64>,
    session_length_s: Option<f64>,
    break_time_s: Option<f64>,
    priority: Option<i64>,
}

fn numbers(f: &GoalForm, errors: &mut Errors) -> Numbers {
    fn parse<T: std::str::FromStr>(
        s: &str,
        field: &str,
        message: &str,
        errors: &mut Errors,
    ) -> Option<T> {
        let s = s.trim();
        if s.is_empty() {
            return None;
        }
        s.parse().map_err(|_| errors.add(field, message)).ok()
    }
    const WHOLE: &str = "enter a whole number";
    const SECONDS: &str = "enter a number of seconds";
    Numbers {
        sessions_per_day: parse(&f.sessions_per_day, "sessions_per_day", WHOLE, errors),
        session_length_s: parse(&f.session_length_s, "session_length_s", SECONDS, errors),
        break_time_s: parse(&f.break_time_s, "break_time_s", SECONDS, errors),
        priority: parse(&f.priority, "priority", WHOLE, errors),
    }
}

fn non_empty(s: &str) -> Option<String> {
    let s = s.trim();
    (!s.is_empty()).then(|| s.to_string())
}

#[derive(Template)]
#[template(path = "goal_form.html")]
struct GoalFormPage {
    title: String,
    nav: Nav,
    patient: Patient,
    /// `None` when creating.
    goal: Option<Goal>,
    action: String,
    advice_sets: Vec<(String, String)>,
    form: GoalForm,
    errors: Errors,
}

async fn advice_sets(state: &AppState) -> Result<Vec<(String, String)>, PageError> {
    let mut conn = state.db.acquire().await?;
    Ok(catalogue::advice_sets(&mut conn)
        .await?
        .into_iter()
        .map(|a| (a.key, a.title))
        .collect())
}

/// The patient record and (to edit it) the goal, read under one guard.
async fn patient_and_goal(
    state: &AppState,
    user: &PageUser,
    patient_id: PatientId,
    goal_id: Option<GoalId>,
) -> Result<(PatientGuard, Patient, Option<Goal>), PageError> {
    let (mut conn, guard) = open(state, user, patient_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let goal = match goal_id {
        Some(id) => Some(service::get(&mut conn, &guard, id).await?),
        None => None,
    };
    Ok((guard, patient, goal))
}

async fn new_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<Response, PageError> {
    let (guard, patient, _) = patient_and_goal(&state, &user, patient_id, None).await?;
    guard.allow(PatientAction::EditGoals)?;
    let form = GoalForm {
        sessions_per_day: "1".into(),
        session_length_s: "600".into(),
        break_time_s: "300".into(),
        start_date: time::OffsetDateTime::now_utc().date().to_string(),
        priority: "0".into(),
        ..GoalForm::default()
    };
    let page = GoalFormPage {
        title: format!("New goal · {}", patient.display_name),
        nav: Nav::from(&user),
        action: format!("/patients/{}/goals/new", patient.id),
        patient,
        goal: None,
        advice_sets: advice_sets(&state).await?,
        form,
        errors: Errors::default(),
    };
    Ok(HtmlTemplate(page).into_response())
}

async fn create_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<GoalForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let mut errors = Errors::default();
    let n = numbers(&form, &mut errors);
    if errors.is_empty() {
        let req = CreateGoal {
            advice_set: form.advice_set.clone(),
            advice_text: non_empty(&form.advice_text),
            sessions_per_day: n.sessions_per_day,
            session_length_s: n.session_length_s,
            break_time_s: n.break_time_s,
            start_date: non_empty(&form.start_date),
            end_date: non_empty(&form.end_date),
            priority: n.priority,
            status: None,
            steering: non_empty(&form.steering),
        };
        match service::create(&state.db, &user.user, patient_id, req).await {
            Ok(goal) => {
                return Ok(
                    Redirect::to(&format!("/patients/{patient_id}/goals/{}", goal.id))
                        .into_response(),
                );
            }
            Err(e) => {
                let (field, message) = field_error(e)?;
                errors.add(&field, &message);
            }
        }
    }
    let (_, patient, _) = patient_and_goal(&state, &user, patient_id, None).await?;
    let page = GoalFormPage {
        title: format!("New goal · {}", patient.display_name),
        nav: Nav::from(&user),
        action: format!("/patients/{}/goals/new", patient.id),
        patient,
        goal: None,
        advice_sets: advice_sets(&state).await?,
        form,
        errors,
    };
    Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
}

async fn edit_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
) -> Result<Response, PageError> {
    let (guard, patient, goal) = patient_and_goal(&state, &user, patient_id, Some(goal_id)).await?;
    let goal = goal.ok_or(PageError::NotFound)?;
    guard.allow(PatientAction::EditGoals)?;
    let page = GoalFormPage {
        title: format!("Edit goal · {}", patient.display_name),
        nav: Nav::from(&user),
        action: format!("/patients/{}/goals/{}/edit", patient.id, goal.id),
        form: GoalForm::from_version(&goal.advice_set, &goal.current),
        patient,
        goal: Some(goal),
        advice_sets: vec![],
        errors: Errors::default(),
    };
    Ok(HtmlTemplate(page).into_response())
}

async fn update_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
    Form(form): Form<GoalForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let mut errors = Errors::default();
    let n = numbers(&form, &mut errors);
    if errors.is_empty() {
        let end_date = non_empty(&form.end_date);
        let req = UpdateGoal {
            advice_text: Some(form.advice_text.clone()),
            sessions_per_day: n.sessions_per_day,
            session_length_s: n.session_length_s,
            break_time_s: n.break_time_s,
            start_date: non_empty(&form.start_date),
            clear_end_date: end_date.is_none(),
            end_date,
            priority: n.priority,
            steering: non_empty(&form.steering),
        };
        match service::update(&state.db, &user.user, patient_id, goal_id, req).await {
            Ok(_) => {
                return Ok(
                    Redirect::to(&format!("/patients/{patient_id}/goals/{goal_id}"))
                        .into_response(),
                );
            }
            Err(e) => {
                let (field, message) = field_error(e)?;
                errors.add(&field, &message);
            }
        }
    }
    let (_, patient, goal) = patient_and_goal(&state, &user, patient_id, Some(goal_id)).await?;
    let goal = goal.ok_or(PageError::NotFound)?;
    let page = GoalFormPage {
        title: format!("Edit goal · {}", patient.display_name),
        nav: Nav::from(&user),
        action: format!("/patients/{}/goals/{}/edit", patient.id, goal.id),
        patient,
        goal: Some(goal),
        advice_sets: vec![],
        form,
        errors,
    };
    Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
}

/// One row of the diff between two versions.
pub struct DiffRow {
    pub field: &'static str,
    pub from: String,
    pub to: String,
    pub changed: bool,
}

/// Field-by-field comparison of two versions, in the order the form shows them.
pub fn diff(a: &GoalVersion, b: &GoalVersion) -> Vec<DiffRow> {
    let opt = |d: &Option<String>| d.clone().unwrap_or_else(|| "none".into());
    let rows: [(&'static str, String, String); 9] = [
        ("Status", a.status.to_string(), b.status.to_string()),
        ("Advice text", a.advice_text.clone(), b.advice_text.clone()),
        (
            "Sessions per day",
            a.sessions_per_day.to_string(),
            b.sessions_per_day.to_string(),
        ),
        (
            "Session length",
            format!("{} s", a.session_length_s),
            format!("{} s", b.session_length_s),
        ),
        (
            "Break prompt at",
            format!("{} s", a.break_time_s),
            format!("{} s", b.break_time_s),
        ),
        ("Start date", a.start_date.clone(), b.start_date.clone()),
        ("End date", opt(&a.end_date), opt(&b.end_date)),
        ("Priority", a.priority.to_string(), b.priority.to_string()),
        (
            "Robot's menu",
            a.steering.describe().into(),
            b.steering.describe().into(),
        ),
    ];
    rows.into_iter()
        .map(|(field, from, to)| DiffRow {
            field,
            changed: from != to,
            from,
            to,
        })
        .collect()
}

#[derive(Debug, Deserialize)]
struct DiffQuery {
    from: Option<i64>,
    to: Option<i64>,
}

#[derive(Template)]
#[template(path = "goal.html")]
struct GoalPage {
    title: String,
    nav: Nav,
    patient: Patient,
    goal: Goal,
    versions: Vec<GoalVersion>,
    can_edit: bool,
    statuses: Vec<&'static str>,
    from: i64,
    to: i64,
    diff: Vec<DiffRow>,
}

async fn show_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
    Query(q): Query<DiffQuery>,
) -> Result<HtmlTemplate<GoalPage>, PageError> {
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let goal = service::get(&mut conn, &guard, goal_id).await?;
    let versions = service::versions(&mut conn, &guard, goal_id).await?;
    drop(conn);
    let last = goal.current_version;
    let to = q.to.filter(|v| (1..=last).contains(v)).unwrap_or(last);
    let from = q
        .from
        .filter(|v| (1..=last).contains(v))
        .unwrap_or((to - 1).max(1));
    let pick = |v: i64| versions.iter().find(|x| x.version == v);
    let diff = match (pick(from), pick(to)) {
        (Some(a), Some(b)) if last > 1 => diff(a, b),
        _ => vec![],
    };
    let statuses = [
        GoalStatus::Active,
        GoalStatus::Paused,
        GoalStatus::Achieved,
        GoalStatus::Cancelled,
    ]
    .into_iter()
    .map(GoalStatus::as_str)
    .filter(|s| *s != goal.status.as_str())
    .collect();
    Ok(HtmlTemplate(GoalPage {
        title: format!("{} · {}", goal.advice_set, patient.display_name),
        nav: Nav::from(&user),
        can_edit: guard.may(PatientAction::EditGoals),
        patient,
        goal,
        versions,
        statuses,
        from,
        to,
        diff,
    }))
}

#[derive(Debug, Deserialize)]
struct StatusForm {
    #[serde(default)]
    csrf: String,
    status: String,
}

async fn set_goal_status(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
    Form(form): Form<StatusForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let status =
        GoalStatus::parse(&form.status).map_err(|_| PageError::Status(StatusCode::BAD_REQUEST))?;
    service::set_status(&state.db, &user.user, patient_id, goal_id, status).await?;
    Ok(Redirect::to(&format!("/patients/{patient_id}/goals/{goal_id}")).into_response())
}
