//! The goal editor: `/patients/{id}/goals/new`, `/patients/{id}/goals/{goal}` (current settings,
//! status, versions with who saved them and the diff between any two) and
//! `/patients/{id}/goals/{goal}/edit`. Every read and write is a goals service call, as in the
//! API, so validation messages are the API's own (`domain::GoalDraft`), shown beside the field
//! they name and all at once in a summary; the form never fills a field the therapist left
//! empty. Each form carries a one-time submission key, so back-and-resubmit saves once.
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Errors, Nav, PagePath, open, require_csrf};
use super::words::{self, AdviceTitles};
use super::{HtmlTemplate, PageError};
use crate::auth::access::PatientAction;
use crate::auth::web::PageUser;
use crate::db::goals::{Goal, GoalVersion};
use crate::db::patients::Patient;
use crate::domain::{GoalId, GoalStatus, PatientId, SubmissionKey};
use crate::service::goals::{
    self as service, Absent, CreateGoal, GoalError, Saved, UpdateGoal, VersionView,
};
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
    submission_key: String,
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
    /// The "add a second active goal with this advice set" box.
    #[serde(default)]
    confirm_duplicate: Option<String>,
    #[serde(default)]
    steering: String,
}

impl GoalForm {
    fn from_version(advice_set: &str, v: &GoalVersion) -> GoalForm {
        GoalForm {
            submission_key: SubmissionKey::new().to_string(),
            advice_set: advice_set.into(),
            advice_text: v.advice_text.clone(),
            sessions_per_day: v.sessions_per_day.to_string(),
            session_length_s: format!("{}", v.session_length_s),
            break_time_s: format!("{}", v.break_time_s),
            start_date: v.start_date.clone(),
            end_date: v.end_date.clone().unwrap_or_default(),
            priority: v.priority.to_string(),
            steering: v.steering.as_str().into(),
            ..GoalForm::default()
        }
    }

    /// The key the form was shown with (a missing or garbled one: none, so the save still
    /// happens once).
    fn key(&self) -> Option<SubmissionKey> {
        self.submission_key.trim().parse().ok()
    }
}

/// The form's numbers: `None` where empty (the service reports it as required) or unreadable
/// (reported here, with a message the service's "required" does not replace).
struct Numbers {
    sessions_per_day: Option<i64>,
    session_length_s: Option<f64>,
    break_time_s: Option<f64>,
    priority: Option<i64>,
}

fn numbers(f: &GoalForm, problems: &mut Vec<(String, String)>) -> Numbers {
    fn parse<T: std::str::FromStr>(
        s: &str,
        field: &str,
        message: &str,
        problems: &mut Vec<(String, String)>,
    ) -> Option<T> {
        let s = s.trim();
        if s.is_empty() {
            return None;
        }
        s.parse()
            .map_err(|_| problems.push((field.into(), message.into())))
            .ok()
    }
    const WHOLE: &str = "enter a whole number";
    const SECONDS: &str = "enter a number of seconds";
    Numbers {
        sessions_per_day: parse(&f.sessions_per_day, "sessions_per_day", WHOLE, problems),
        session_length_s: parse(&f.session_length_s, "session_length_s", SECONDS, problems),
        break_time_s: parse(&f.break_time_s, "break_time_s", SECONDS, problems),
        priority: parse(&f.priority, "priority", WHOLE, problems),
    }
}

fn non_empty(s: &str) -> Option<String> {
    let s = s.trim();
    (!s.is_empty()).then(|| s.to_string())
}

/// The label of a form field, for the error summary.
fn label(field: &str) -> &'static str {
    match field {
        "advice_set" => "Advice set",
        "advice_text" => "Advice text",
        "sessions_per_day" => "Sessions per day",
        "priority" => "Priority",
        "session_length_s" => "Session length",
        "break_time_s" => "Break prompt",
        "start_date" => "Start date",
        "end_date" => "End date",
        _ => "Form",
    }
}

/// One line of the error summary above the form: a link to the field and its message.
pub struct SummaryLine {
    pub field: String,
    pub label: &'static str,
    pub message: String,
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
    summary: Vec<SummaryLine>,
    /// The active goal that already uses the chosen advice set (asks for the confirmation box).
    duplicate: Option<Box<Goal>>,
    /// The field the cursor goes to: the first one to correct.
    focus: Option<String>,
}

impl GoalFormPage {
    /// The input type of a field: `text` when its value would not survive the browser's date
    /// or number input (which empties a value it cannot read), so a bad value stays visible.
    fn kind(&self, field: &str) -> &'static str {
        let (value, normal) = match field {
            "start_date" => (&self.form.start_date, "date"),
            "end_date" => (&self.form.end_date, "date"),
            "sessions_per_day" => (&self.form.sessions_per_day, "number"),
            "priority" => (&self.form.priority, "number"),
            "session_length_s" => (&self.form.session_length_s, "number"),
            "break_time_s" => (&self.form.break_time_s, "number"),
            _ => return "text",
        };
        let v = value.trim();
        let readable = v.is_empty()
            || match normal {
                "date" => {
                    let fmt = time::macros::format_description!("[year]-[month]-[day]");
                    time::Date::parse(v, fmt).is_ok()
                }
                _ => v.parse::<f64>().is_ok_and(f64::is_finite),
            };
        if readable { normal } else { "text" }
    }

    fn focused(&self, field: &str) -> bool {
        self.focus.as_deref() == Some(field)
    }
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

/// The form page, fresh or with what went wrong (then answered 422).
async fn form_page(
    state: &AppState,
    user: &PageUser,
    patient: Patient,
    goal: Option<Goal>,
    form: GoalForm,
    problems: Vec<(String, String)>,
    duplicate: Option<Box<Goal>>,
) -> Result<Response, PageError> {
    let mut summary: Vec<SummaryLine> = problems
        .iter()
        .map(|(field, message)| SummaryLine {
            field: field.clone(),
            label: label(field),
            message: message.clone(),
        })
        .collect();
    if let Some(d) = &duplicate {
        summary.push(SummaryLine {
            field: "confirm_duplicate".into(),
            label: "Advice set",
            message: format!(
                "the active goal started {} already uses it; tick the box to add a second one",
                d.current.start_date
            ),
        });
    }
    let focus = summary.first().map(|l| l.field.clone());
    let failed = !summary.is_empty();
    let (title, action) = match &goal {
        Some(g) => (
            format!("Edit goal · {}", patient.display_name),
            format!("/patients/{}/goals/{}/edit", patient.id, g.id),
        ),
        None => (
            format!("New goal · {}", patient.display_name),
            format!("/patients/{}/goals/new", patient.id),
        ),
    };
    let page = GoalFormPage {
        title,
        nav: Nav::from(user),
        action,
        advice_sets: if goal.is_none() {
            advice_sets(state).await?
        } else {
            vec![]
        },
        patient,
        goal,
        form,
        errors: Errors::from(problems),
        summary,
        duplicate,
        focus,
    };
    let status = if failed {
        StatusCode::UNPROCESSABLE_ENTITY
    } else {
        StatusCode::OK
    };
    Ok((status, HtmlTemplate(page)).into_response())
}

async fn new_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<Response, PageError> {
    let (guard, patient, _) = patient_and_goal(&state, &user, patient_id, None).await?;
    guard.allow(PatientAction::EditGoals)?;
    // The documented defaults are shown, to keep or change; how often is the therapist's call.
    let today = crate::plan::local_date(&patient.timezone, time::OffsetDateTime::now_utc())?;
    let form = GoalForm {
        submission_key: SubmissionKey::new().to_string(),
        session_length_s: "600".into(),
        break_time_s: "300".into(),
        start_date: today.to_string(),
        priority: "0".into(),
        ..GoalForm::default()
    };
    form_page(&state, &user, patient, None, form, vec![], None).await
}

/// Where a save leads: the goal, with a note when the save did something unexpected.
fn after_save(patient_id: PatientId, goal_id: GoalId, saved: Saved) -> Response {
    let note = match saved {
        Saved::Created | Saved::Versioned => "",
        Saved::Unchanged => "?saved=unchanged",
        Saved::Resubmitted => "?saved=resubmitted",
    };
    Redirect::to(&format!("/patients/{patient_id}/goals/{goal_id}{note}")).into_response()
}

/// Fields to correct with their messages.
type Problems = Vec<(String, String)>;

/// The problems to show after a refused save: the form's own first, then the service's.
fn refused(
    mut problems: Vec<(String, String)>,
    e: GoalError,
) -> Result<(Problems, Option<Box<Goal>>), PageError> {
    match e {
        GoalError::Refused {
            problems: more,
            duplicate,
        } => {
            service::add_problems(&mut problems, more);
            Ok((problems, duplicate))
        }
        GoalError::Api(e) => Err(PageError::from(e)),
    }
}

async fn create_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<GoalForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let mut problems = vec![];
    let n = numbers(&form, &mut problems);
    // A number the form could not read goes as missing, which the service refuses: the
    // request saves nothing while still checking every other field.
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
        confirm_duplicate: form.confirm_duplicate.is_some(),
        submission_key: form.key(),
    };
    let e = match service::create(&state.db, &user.user, patient_id, req, Absent::Required).await {
        Ok((goal, saved)) => return Ok(after_save(patient_id, goal.id, saved)),
        Err(e) => e,
    };
    let (problems, duplicate) = refused(problems, e)?;
    let (_, patient, _) = patient_and_goal(&state, &user, patient_id, None).await?;
    form_page(&state, &user, patient, None, form, problems, duplicate).await
}

async fn edit_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
) -> Result<Response, PageError> {
    let (guard, patient, goal) = patient_and_goal(&state, &user, patient_id, Some(goal_id)).await?;
    let goal = goal.ok_or(PageError::NotFound)?;
    guard.allow(PatientAction::EditGoals)?;
    let form = GoalForm::from_version(&goal.advice_set, &goal.current);
    form_page(&state, &user, patient, Some(goal), form, vec![], None).await
}

async fn update_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
    Form(form): Form<GoalForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let mut problems = vec![];
    let n = numbers(&form, &mut problems);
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
        submission_key: form.key(),
    };
    let e = match service::update(
        &state.db,
        &user.user,
        patient_id,
        goal_id,
        req,
        Absent::Required,
    )
    .await
    {
        Ok((goal, saved)) => return Ok(after_save(patient_id, goal.id, saved)),
        Err(e) => e,
    };
    let (problems, duplicate) = refused(problems, e)?;
    let (_, patient, goal) = patient_and_goal(&state, &user, patient_id, Some(goal_id)).await?;
    let goal = goal.ok_or(PageError::NotFound)?;
    form_page(
        &state,
        &user,
        patient,
        Some(goal),
        form,
        problems,
        duplicate,
    )
    .await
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
            words::minutes(a.session_length_s),
            words::minutes(b.session_length_s),
        ),
        (
            "Break prompt at",
            words::minutes(a.break_time_s),
            words::minutes(b.break_time_s),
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
struct GoalQuery {
    from: Option<i64>,
    to: Option<i64>,
    /// Set by a save that did something other than save anew (`unchanged`, `resubmitted`).
    saved: Option<String>,
}

#[derive(Template)]
#[template(path = "goal.html")]
struct GoalPage {
    title: String,
    nav: Nav,
    patient: Patient,
    goal: Goal,
    /// The advice set's title ("Pelvic tilt"), not its key.
    advice_title: String,
    versions: Vec<VersionView>,
    can_edit: bool,
    statuses: Vec<&'static str>,
    from: i64,
    to: i64,
    diff: Vec<DiffRow>,
    notice: Option<&'static str>,
}

impl GoalPage {
    fn mins(&self, seconds: &f64) -> String {
        words::minutes(*seconds)
    }
}

async fn show_goal(
    State(state): State<AppState>,
    user: PageUser,
    PagePath((patient_id, goal_id)): PagePath<(PatientId, GoalId)>,
    Query(q): Query<GoalQuery>,
) -> Result<HtmlTemplate<GoalPage>, PageError> {
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let goal = service::get(&mut conn, &guard, goal_id).await?;
    let versions = service::versions(&mut conn, &guard, goal_id).await?;
    let advice_title =
        AdviceTitles::new(catalogue::advice_sets(&mut conn).await?).title(&goal.advice_set);
    drop(conn);
    let last = goal.current_version;
    let to = q.to.filter(|v| (1..=last).contains(v)).unwrap_or(last);
    let from = q
        .from
        .filter(|v| (1..=last).contains(v))
        .unwrap_or((to - 1).max(1));
    let pick = |v: i64| {
        versions
            .iter()
            .find(|x| x.version.version == v)
            .map(|x| &x.version)
    };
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
    let notice = match q.saved.as_deref() {
        Some("unchanged") => Some("Nothing changed, so no new version was saved."),
        Some("resubmitted") => Some(
            "That form had been submitted already, so nothing was saved again. This is what it saved.",
        ),
        _ => None,
    };
    Ok(HtmlTemplate(GoalPage {
        title: format!("{advice_title} · {}", patient.display_name),
        nav: Nav::from(&user),
        can_edit: guard.may(PatientAction::EditGoals),
        advice_title,
        patient,
        goal,
        versions,
        statuses,
        from,
        to,
        diff,
        notice,
    }))
}

#[derive(Debug, Deserialize)]
struct StatusForm {
    #[serde(default)]
    csrf: String,
    status: String,
    /// `yes` from the cancel confirmation.
    #[serde(default)]
    confirm: Option<String>,
    #[serde(default)]
    confirm_duplicate: Option<String>,
}

/// What a status change asks to confirm before it is made.
pub enum Confirm {
    /// Cancelling a goal stops it for good (until someone makes it active again).
    Cancel,
    /// Another active goal already uses the advice set.
    Duplicate(Box<Goal>),
}

#[derive(Template)]
#[template(path = "goal_status.html")]
struct ConfirmPage {
    title: String,
    nav: Nav,
    patient: Patient,
    goal: Goal,
    status: &'static str,
    confirm: Confirm,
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
    // A cancel takes a second, explicit step (no JavaScript needed): the confirmation page.
    let confirm = if status == GoalStatus::Cancelled && form.confirm.as_deref() != Some("yes") {
        Confirm::Cancel
    } else {
        let confirmed = form.confirm_duplicate.is_some();
        match service::set_status(
            &state.db, &user.user, patient_id, goal_id, status, confirmed,
        )
        .await
        {
            Ok(_) => {
                return Ok(
                    Redirect::to(&format!("/patients/{patient_id}/goals/{goal_id}"))
                        .into_response(),
                );
            }
            Err(GoalError::Refused {
                duplicate: Some(d), ..
            }) => Confirm::Duplicate(d),
            Err(GoalError::Refused { .. }) => return Err(PageError::Status(StatusCode::CONFLICT)),
            Err(GoalError::Api(e)) => return Err(e.into()),
        }
    };
    let (guard, patient, goal) = patient_and_goal(&state, &user, patient_id, Some(goal_id)).await?;
    guard.allow(PatientAction::EditGoals)?;
    let goal = goal.ok_or(PageError::NotFound)?;
    Ok(HtmlTemplate(ConfirmPage {
        title: format!("Confirm · {}", goal.advice_set),
        nav: Nav::from(&user),
        patient,
        goal,
        status: status.as_str(),
        confirm,
    })
    .into_response())
}
