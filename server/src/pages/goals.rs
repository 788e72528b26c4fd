//! The goal editor: `/patients/{id}/goals/new`, `/patients/{id}/goals/{goal}` (current settings,
//! status, versions and the diff between any two) and `/patients/{id}/goals/{goal}/edit`.
//! Every read and write goes through the goals API handlers, so validation messages are the
//! API's own (`domain::GoalSettings::parse`), shown beside the field they name.
use askama::Template;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Router};
use serde::Deserialize;

use super::patients::Nav;
use super::via_api::{args, body, field_error, may, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::api::goals::{self as api, CreateGoal, SetGoalStatus, UpdateGoal};
use crate::api::patients as api_patients;
use crate::auth::access::PatientAction;
use crate::auth::web::PageUser;
use crate::db;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::patients::Patient;
use crate::domain::GoalStatus;
use crate::extract::ApiJson;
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

/// Validation messages by field name.
#[derive(Default)]
pub struct Errors(Vec<(String, String)>);

impl Errors {
    /// The message for `field`, if any.
    pub fn of(&self, field: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(f, _)| f == field)
            .map(|(_, m)| m.as_str())
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn add(&mut self, field: &str, message: &str) {
        self.0.push((field.into(), message.into()));
    }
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

async fn patient_for(
    state: &AppState,
    user: &PageUser,
    patient_id: &str,
) -> Result<Patient, PageError> {
    let (s, staff, p) = args(state, user, patient_id.to_string());
    body(api_patients::get_patient(s, staff, p).await)
}

async fn advice_sets(state: &AppState) -> Result<Vec<(String, String)>, PageError> {
    let mut conn = state.db.acquire().await?;
    Ok(db::advice_sets::list(&mut conn)
        .await?
        .into_iter()
        .map(|a| (a.key, a.title))
        .collect())
}

async fn new_goal(
    State(state): State<AppState>,
    user: PageUser,
    Path(patient_id): Path<String>,
) -> Result<Response, PageError> {
    let patient = patient_for(&state, &user, &patient_id).await?;
    if !may(&user, PatientAction::EditGoals) {
        return Err(PageError::Forbidden);
    }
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
    Path(patient_id): Path<String>,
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
        };
        let (s, staff, p) = args(&state, &user, patient_id.clone());
        match api::create_goal(s, staff, p, ApiJson(req)).await {
            Ok((_, ApiJson(goal))) => {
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
    let patient = patient_for(&state, &user, &patient_id).await?;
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

async fn goal_for(
    state: &AppState,
    user: &PageUser,
    patient_id: &str,
    goal_id: &str,
) -> Result<Goal, PageError> {
    let (s, staff, p) = args(state, user, (patient_id.to_string(), goal_id.to_string()));
    body(api::get_goal(s, staff, p).await)
}

async fn edit_goal(
    State(state): State<AppState>,
    user: PageUser,
    Path((patient_id, goal_id)): Path<(String, String)>,
) -> Result<Response, PageError> {
    let patient = patient_for(&state, &user, &patient_id).await?;
    let goal = goal_for(&state, &user, &patient_id, &goal_id).await?;
    if !may(&user, PatientAction::EditGoals) {
        return Err(PageError::Forbidden);
    }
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
    Path((patient_id, goal_id)): Path<(String, String)>,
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
        };
        let (s, staff, p) = args(&state, &user, (patient_id.clone(), goal_id.clone()));
        match api::update_goal(s, staff, p, ApiJson(req)).await {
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
    let patient = patient_for(&state, &user, &patient_id).await?;
    let goal = goal_for(&state, &user, &patient_id, &goal_id).await?;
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
    let rows: [(&'static str, String, String); 8] = [
        ("Status", a.status.clone(), b.status.clone()),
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
    Path((patient_id, goal_id)): Path<(String, String)>,
    Query(q): Query<DiffQuery>,
) -> Result<HtmlTemplate<GoalPage>, PageError> {
    let patient = patient_for(&state, &user, &patient_id).await?;
    let goal = goal_for(&state, &user, &patient_id, &goal_id).await?;
    let (s, staff, p) = args(&state, &user, (patient_id.clone(), goal_id.clone()));
    let versions = body(api::list_goal_versions(s, staff, p).await)?;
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
    .filter(|s| *s != goal.status)
    .collect();
    Ok(HtmlTemplate(GoalPage {
        title: format!("{} · {}", goal.advice_set, patient.display_name),
        nav: Nav::from(&user),
        can_edit: may(&user, PatientAction::EditGoals),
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
    Path((patient_id, goal_id)): Path<(String, String)>,
    Form(form): Form<StatusForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let status =
        GoalStatus::parse(&form.status).map_err(|_| PageError::Status(StatusCode::BAD_REQUEST))?;
    let (s, staff, p) = args(&state, &user, (patient_id.clone(), goal_id.clone()));
    body(api::set_goal_status(s, staff, p, ApiJson(SetGoalStatus { status })).await)?;
    Ok(Redirect::to(&format!("/patients/{patient_id}/goals/{goal_id}")).into_response())
}
