//! `/patients` (the staff member's patients with search and badges), `/patients/new`,
//! `/patients/{id}`: one patient's goals, sessions timeline, robots, inference jobs and models,
//! and `/patients/{id}/edit` and `/patients/{id}/archive` (the record's details, and archiving
//! it after a confirmation: the data is kept, the patient leaves the lists).
use askama::Template;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::{Form, Router};
use serde::Deserialize;

use super::layout::{Errors, Nav, PagePath, field_error, open, require_csrf};
use super::overview::{self, RobotBadge, Timeline, WeekProgress};
use super::words::{self, AdviceTitles};
use super::{HtmlTemplate, PageError};
use crate::auth::access::PatientAction;
use crate::auth::web::PageUser;
use crate::db::goals::Goal;
use crate::db::jobs::Job;
use crate::db::patients::{Patient, PatientFields};
use crate::db::sessions::SessionSummary;
use crate::domain::{PatientId, Timestamp};
use crate::error::ApiError;
use crate::service::models::ModelSummary;
use crate::service::patients::{self as service, CreatePatient, UpdatePatient};
use crate::service::teaching::{self, NextAdviceView};
use crate::service::{PatientGuard, adherence, catalogue, goals, models, plan, robots, sessions};
use crate::state::AppState;

/// How many jobs the patient page lists.
const JOBS_SHOWN: i64 = 8;
/// How many recent sessions the patient page lists.
const SESSIONS_SHOWN: i64 = 20;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list_patients).post(create_patient))
        .route("/patients/new", get(new_patient))
        .route("/patients/{patient_id}", get(show_patient))
        .route(
            "/patients/{patient_id}/edit",
            get(edit_patient).post(update_patient),
        )
        .route(
            "/patients/{patient_id}/archive",
            get(confirm_archive).post(archive_patient),
        )
}

/// A patient in the list with its badges (`None` where the role may not read clinical data).
pub struct PatientRow {
    pub patient: Patient,
    pub robots: Vec<RobotBadge>,
    pub last_session: Option<String>,
    pub week: Option<WeekProgress>,
}

impl PatientRow {
    pub fn online(&self) -> usize {
        self.robots.iter().filter(|r| r.state == "online").count()
    }
    pub fn offline(&self) -> usize {
        self.robots.iter().filter(|r| r.state == "offline").count()
    }
    pub fn stale(&self) -> usize {
        self.robots.iter().filter(|r| r.stale).count()
    }
}

#[derive(Template)]
#[template(path = "patients.html")]
struct PatientsPage {
    title: String,
    nav: Nav,
    rows: Vec<PatientRow>,
    q: String,
    total: usize,
    can_add: bool,
}

#[derive(Deserialize)]
struct ListQuery {
    #[serde(default)]
    q: String,
}

/// The robots of a patient with online/stale badges (reads no clinical data).
async fn robot_badges(
    conn: &mut sqlx::AnyConnection,
    guard: &PatientGuard,
    now: time::OffsetDateTime,
) -> Result<Vec<RobotBadge>, PageError> {
    let list = robots::list(conn, guard).await?;
    let latest = plan::latest_version(conn, guard).await?;
    Ok(overview::robot_badges(list, latest, now))
}

async fn list_patients(
    State(state): State<AppState>,
    user: PageUser,
    Query(query): Query<ListQuery>,
) -> Result<HtmlTemplate<PatientsPage>, PageError> {
    let mut conn = state.db.acquire().await?;
    let patients = service::list(&mut conn, &user.user, false).await?;
    let total = patients.len();
    let needle = query.q.trim().to_lowercase();
    let now = time::OffsetDateTime::now_utc();
    let mut rows = vec![];
    for patient in patients {
        if !needle.is_empty() && !patient.display_name.to_lowercase().contains(&needle) {
            continue;
        }
        let guard = PatientGuard::staff(&mut conn, &user.user, patient.id).await?;
        let robots = robot_badges(&mut conn, &guard, now).await?;
        // The badges summarise goals and sessions: read (and audited) as the API's lists.
        let (last_session, week) = if guard.may(PatientAction::ReadClinical) {
            let sessions = sessions::list(&mut conn, &guard, Some(1)).await?;
            let days = adherence::days(&mut conn, &guard, 7, now).await?;
            (
                sessions
                    .first()
                    .map(|s| s.started_at.local_minute(&patient.timezone)),
                Some(overview::week_progress(&days)),
            )
        } else {
            (None, None)
        };
        rows.push(PatientRow {
            patient,
            robots,
            last_session,
            week,
        });
    }
    Ok(HtmlTemplate(PatientsPage {
        title: "Patients".into(),
        nav: Nav::from(&user),
        rows,
        total,
        q: query.q,
        can_add: service::may_create(&user.user),
    }))
}

#[derive(Debug, Default, Deserialize)]
struct PatientForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    display_name: String,
    #[serde(default)]
    date_of_birth: String,
    #[serde(default)]
    timezone: String,
    #[serde(default)]
    notes: String,
}

impl PatientForm {
    fn from_patient(p: &Patient) -> PatientForm {
        PatientForm {
            csrf: String::new(),
            display_name: p.display_name.clone(),
            date_of_birth: p.date_of_birth.clone().unwrap_or_default(),
            timezone: p.timezone.clone(),
            notes: p.notes.clone(),
        }
    }
}

/// The form's text, trimmed; empty as `None`.
fn opt(s: &str) -> Option<String> {
    Some(s.trim().to_string()).filter(|s| !s.is_empty())
}

/// The patient form, to add a patient (`patient: None`) or edit one.
#[derive(Template)]
#[template(path = "patient_form.html")]
struct PatientFormPage {
    title: String,
    nav: Nav,
    patient: Option<Patient>,
    form: PatientForm,
    errors: Errors,
}

impl PatientFormPage {
    /// A date input cannot show a date it cannot read: a refused one is shown as typed text.
    fn date_kind(&self) -> &'static str {
        if self.errors.of("date_of_birth").is_some() {
            "text"
        } else {
            "date"
        }
    }

    fn action(&self) -> String {
        match &self.patient {
            Some(p) => format!("/patients/{}/edit", p.id),
            None => "/patients".into(),
        }
    }
}

async fn new_patient(user: PageUser) -> Result<HtmlTemplate<PatientFormPage>, PageError> {
    if !service::may_create(&user.user) {
        return Err(PageError::Forbidden);
    }
    Ok(HtmlTemplate(PatientFormPage {
        title: "New patient".into(),
        nav: Nav::from(&user),
        patient: None,
        form: PatientForm {
            timezone: "Europe/Amsterdam".into(),
            ..PatientForm::default()
        },
        errors: Default::default(),
    }))
}

async fn create_patient(
    State(state): State<AppState>,
    user: PageUser,
    Form(form): Form<PatientForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let req = CreatePatient {
        display_name: form.display_name.clone(),
        date_of_birth: opt(&form.date_of_birth),
        notes: opt(&form.notes),
        timezone: opt(&form.timezone),
    };
    let fields = req.fields();
    match service::create(&state.db, &user.user, req).await {
        Ok(p) => Ok(Redirect::to(&format!("/patients/{}", p.id)).into_response()),
        Err(e) => {
            let errors = every_problem(e, &fields)?;
            let page = PatientFormPage {
                title: "New patient".into(),
                nav: Nav::from(&user),
                patient: None,
                form,
                errors,
            };
            Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
        }
    }
}

/// The errors a refused record form shows: every problem with its fields at once (the service
/// answers the first); a refusal that is not about the fields passes on.
fn every_problem(e: ApiError, fields: &PatientFields) -> Result<Errors, PageError> {
    let (field, message) = field_error(e)?;
    let mut errors = Errors::default();
    let all = service::problems(fields);
    if all.iter().any(|(f, _)| *f == field) {
        for (f, m) in all {
            errors.add(f, &m);
        }
    } else {
        errors.add(&field, &message);
    }
    Ok(errors)
}

/// The record of a patient the caller may edit (admins, linked therapists; else 403/404).
async fn editable(
    state: &AppState,
    user: &PageUser,
    patient_id: PatientId,
) -> Result<Patient, PageError> {
    let (mut conn, guard) = open(state, user, patient_id).await?;
    guard.allow(PatientAction::EditRecord)?;
    Ok(service::get(&mut conn, &guard).await?)
}

async fn edit_patient(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<HtmlTemplate<PatientFormPage>, PageError> {
    let patient = editable(&state, &user, patient_id).await?;
    Ok(HtmlTemplate(PatientFormPage {
        title: format!("Edit · {}", patient.display_name),
        nav: Nav::from(&user),
        form: PatientForm::from_patient(&patient),
        patient: Some(patient),
        errors: Errors::default(),
    }))
}

async fn update_patient(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<PatientForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    let date_of_birth = opt(&form.date_of_birth);
    let req = UpdatePatient {
        display_name: Some(form.display_name.clone()),
        clear_date_of_birth: date_of_birth.is_none(),
        date_of_birth,
        notes: Some(form.notes.trim().to_string()),
        timezone: Some(form.timezone.trim().to_string()),
    };
    // The form sends every field, so what it asks for is the whole record.
    let fields = PatientFields {
        display_name: form.display_name.clone(),
        date_of_birth: req.date_of_birth.clone(),
        notes: form.notes.trim().to_string(),
        timezone: form.timezone.trim().to_string(),
    };
    match service::update(&state.db, &user.user, patient_id, req).await {
        Ok(p) => Ok(Redirect::to(&format!("/patients/{}", p.id)).into_response()),
        Err(e) => {
            let errors = every_problem(e, &fields)?;
            let patient = editable(&state, &user, patient_id).await?;
            let page = PatientFormPage {
                title: format!("Edit · {}", patient.display_name),
                nav: Nav::from(&user),
                patient: Some(patient),
                form,
                errors,
            };
            Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
        }
    }
}

#[derive(Template)]
#[template(path = "patient_archive.html")]
struct ArchivePage {
    title: String,
    nav: Nav,
    patient: Patient,
    /// Shown again after a submit without the confirmation box ticked.
    unconfirmed: bool,
}

async fn confirm_archive(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<HtmlTemplate<ArchivePage>, PageError> {
    let patient = editable(&state, &user, patient_id).await?;
    Ok(HtmlTemplate(ArchivePage {
        title: format!("Archive · {}", patient.display_name),
        nav: Nav::from(&user),
        patient,
        unconfirmed: false,
    }))
}

#[derive(Debug, Deserialize)]
struct ArchiveForm {
    #[serde(default)]
    csrf: String,
    #[serde(default)]
    confirm: Option<String>,
}

async fn archive_patient(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
    Form(form): Form<ArchiveForm>,
) -> Result<Response, PageError> {
    require_csrf(&user, &form.csrf)?;
    if form.confirm.as_deref() != Some("yes") {
        let patient = editable(&state, &user, patient_id).await?;
        let page = ArchivePage {
            title: format!("Archive · {}", patient.display_name),
            nav: Nav::from(&user),
            patient,
            unconfirmed: true,
        };
        return Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response());
    }
    service::archive(&state.db, &user.user, patient_id).await?;
    Ok(Redirect::to(&format!("/patients/{patient_id}")).into_response())
}

#[derive(Template)]
#[template(path = "patient.html")]
struct PatientPage {
    title: String,
    nav: Nav,
    patient: Patient,
    clinical: bool,
    /// Therapists see the model's jobs and versions; caregivers read the care report instead.
    diagnostics: bool,
    can_edit_record: bool,
    can_edit_goals: bool,
    can_manage_robots: bool,
    goals: Vec<Goal>,
    sessions: Vec<SessionSummary>,
    timeline: Timeline,
    week: WeekProgress,
    robots: Vec<RobotBadge>,
    jobs: Vec<Job>,
    models: Vec<ModelSummary>,
    /// Which advice set to schedule next (therapists), and its chart.
    next_advice: Option<NextAdviceView>,
    next_advice_chart: String,
    titles: AdviceTitles,
    /// Whether the patient's choices changed recently (words; numbers for therapists).
    drift: Option<crate::reports::drift::DriftFlag>,
}

impl PatientPage {
    fn job_percent(&self, job: &Job) -> i64 {
        super::jobs::percent(job)
    }
    fn job_live(&self, job: &Job) -> bool {
        super::jobs::live(job)
    }
    fn legend(&self) -> [crate::reports::adherence::DayState; 6] {
        overview::LEGEND
    }
    /// A time in the patient's zone.
    fn short(&self, ts: &Timestamp) -> String {
        ts.local_minute(&self.patient.timezone)
    }
    fn title(&self, advice_set: &str) -> String {
        self.titles.title(advice_set)
    }
    fn mins(&self, seconds: &f64) -> String {
        words::minutes(*seconds)
    }
    fn ended(&self, s: &SessionSummary) -> &'static str {
        crate::service::sessions::end_reason_words(s.end_reason)
    }
}

async fn show_patient(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<HtmlTemplate<PatientPage>, PageError> {
    // One connection and one guard; each thing shown is one service read with its audit row.
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let patient = service::get(&mut conn, &guard).await?;
    let clinical = guard.may(PatientAction::ReadClinical);
    let diagnostics = guard.may(PatientAction::ReadDiagnostics);
    let now = time::OffsetDateTime::now_utc();
    let (goals, sessions, jobs, models, days) = if clinical {
        (
            goals::list(&mut conn, &guard).await?,
            sessions::list(&mut conn, &guard, Some(SESSIONS_SHOWN)).await?,
            // The model's jobs and versions are diagnostics: caregivers read the care report.
            if diagnostics {
                models::jobs(&mut conn, &guard, JOBS_SHOWN).await?
            } else {
                vec![]
            },
            if diagnostics {
                models::list(&mut conn, &guard).await?
            } else {
                vec![]
            },
            Some(adherence::days(&mut conn, &guard, overview::TIMELINE_DAYS, now).await?),
        )
    } else {
        (vec![], vec![], vec![], vec![], None)
    };
    let drift = if clinical {
        crate::service::drift::current(&mut conn, &guard).await?
    } else {
        None
    };
    let next_advice = if clinical && diagnostics {
        Some(teaching::next_advice(&mut conn, &guard).await?)
    } else {
        None
    };
    let robots = robot_badges(&mut conn, &guard, now).await?;
    let titles = AdviceTitles::new(catalogue::advice_sets(&mut conn).await?);
    drop(conn);
    let (timeline, week) = match &days {
        Some(d) => (overview::timeline(&goals, d), overview::week_progress(d)),
        None => (
            overview::Timeline {
                days: vec![],
                rows: vec![],
            },
            overview::WeekProgress { done: 0, target: 0 },
        ),
    };
    Ok(HtmlTemplate(PatientPage {
        title: patient.display_name.clone(),
        nav: Nav::from(&user),
        can_edit_record: guard.may(PatientAction::EditRecord),
        can_edit_goals: guard.may(PatientAction::EditGoals),
        can_manage_robots: guard.may(PatientAction::ManageRobots),
        patient,
        clinical,
        diagnostics,
        goals,
        sessions,
        timeline,
        week,
        robots,
        jobs,
        models,
        next_advice_chart: next_advice
            .as_ref()
            .map_or_else(String::new, super::teaching::next_advice_chart),
        next_advice,
        titles,
        drift,
    }))
}
