//! `/patients` (the staff member's patients with search and badges), `/patients/new`, and
//! `/patients/{id}`: one patient's goals, sessions timeline, robots, inference jobs and models.
use askama::Template;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::routing::get;
use axum::{Form, Router};
use serde::Deserialize;

use super::overview::{self, RobotBadge, Timeline, WeekProgress};
use super::via_api::{args, body, field_error, may, require_csrf};
use super::{HtmlTemplate, PageError};
use crate::api::inference::{self as api_inference, ModelSummary};
use crate::api::patients::{self as api_patients, CreatePatient};
use crate::auth::access::{self, PatientAction};
use crate::auth::web::PageUser;
use crate::db;
use crate::db::audit::Actor;
use crate::db::goals::Goal;
use crate::db::jobs::Job;
use crate::db::patients::Patient;
use crate::db::sessions::SessionSummary;
use crate::domain::Role;
use crate::extract::ApiJson;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list_patients).post(create_patient))
        .route("/patients/new", get(new_patient))
        .route("/patients/{patient_id}", get(show_patient))
}

/// What the base layout needs to show the signed-in user.
pub struct Nav {
    pub display_name: String,
    pub role: String,
    pub csrf: String,
}

impl From<&PageUser> for Nav {
    fn from(u: &PageUser) -> Self {
        Nav {
            display_name: u.user.display_name.clone(),
            role: u.user.role.clone(),
            csrf: u.csrf.clone(),
        }
    }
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
    conn: &mut sqlx::SqliteConnection,
    patient_id: &str,
    now: time::OffsetDateTime,
) -> Result<Vec<RobotBadge>, PageError> {
    let robots = db::robots::list_for_patient(conn, patient_id).await?;
    let latest = db::plans::latest(conn, patient_id).await?.map(|(v, _)| v);
    Ok(overview::robot_badges(robots, latest, now))
}

async fn list_patients(
    State(state): State<AppState>,
    user: PageUser,
    Query(query): Query<ListQuery>,
) -> Result<HtmlTemplate<PatientsPage>, PageError> {
    let mut conn = state.db.acquire().await?;
    let patients = if user.user.role() == Role::Admin {
        db::patients::list_all(&mut conn, false).await?
    } else {
        db::patients::list_for_user(&mut conn, &user.user.id, false).await?
    };
    db::audit::record(
        &mut conn,
        Actor::User(&user.user.id),
        "list",
        None,
        "patient",
        None,
    )
    .await?;
    let total = patients.len();
    let needle = query.q.trim().to_lowercase();
    let clinical = access::role_allows(user.user.role(), PatientAction::ReadClinical);
    let now = time::OffsetDateTime::now_utc();
    let mut rows = vec![];
    for patient in patients {
        if !needle.is_empty() && !patient.display_name.to_lowercase().contains(&needle) {
            continue;
        }
        let robots = robot_badges(&mut conn, &patient.id, now).await?;
        let (last_session, week) = if clinical {
            // The badges summarise goals and sessions: audited like the API's lists of them.
            let actor = Actor::User(&user.user.id);
            db::audit::record(&mut conn, actor, "list", Some(&patient.id), "goal", None).await?;
            db::audit::record(&mut conn, actor, "list", Some(&patient.id), "session", None).await?;
            let goals = db::goals::list_for_patient(&mut conn, &patient.id).await?;
            let sessions = db::sessions::list_for_patient(&mut conn, &patient.id, 200).await?;
            (
                sessions
                    .first()
                    .map(|s| overview::short_time(&s.started_at)),
                Some(overview::week_progress(&goals, &sessions, now)),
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
        can_add: matches!(user.user.role(), Role::Admin | Role::Therapist),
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

#[derive(Template)]
#[template(path = "patient_form.html")]
struct PatientFormPage {
    title: String,
    nav: Nav,
    form: PatientForm,
    errors: super::goals::Errors,
}

async fn new_patient(user: PageUser) -> Result<HtmlTemplate<PatientFormPage>, PageError> {
    if !matches!(user.user.role(), Role::Admin | Role::Therapist) {
        return Err(PageError::Forbidden);
    }
    Ok(HtmlTemplate(PatientFormPage {
        title: "New patient".into(),
        nav: Nav::from(&user),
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
    let opt = |s: &str| Some(s.trim().to_string()).filter(|s| !s.is_empty());
    let req = CreatePatient {
        display_name: form.display_name.clone(),
        date_of_birth: opt(&form.date_of_birth),
        notes: opt(&form.notes),
        timezone: opt(&form.timezone),
    };
    let staff = super::via_api::staff(&user);
    match api_patients::create_patient(State(state), staff, ApiJson(req)).await {
        Ok((_, ApiJson(p))) => Ok(Redirect::to(&format!("/patients/{}", p.id)).into_response()),
        Err(e) => {
            let (field, message) = field_error(e)?;
            let mut errors = super::goals::Errors::default();
            errors.add(&field, &message);
            let page = PatientFormPage {
                title: "New patient".into(),
                nav: Nav::from(&user),
                form,
                errors,
            };
            Ok((StatusCode::UNPROCESSABLE_ENTITY, HtmlTemplate(page)).into_response())
        }
    }
}

#[derive(Template)]
#[template(path = "patient.html")]
struct PatientPage {
    title: String,
    nav: Nav,
    patient: Patient,
    clinical: bool,
    can_edit_goals: bool,
    can_manage_robots: bool,
    goals: Vec<Goal>,
    sessions: Vec<SessionSummary>,
    timeline: Timeline,
    week: WeekProgress,
    robots: Vec<RobotBadge>,
    jobs: Vec<Job>,
    models: Vec<ModelSummary>,
}

impl PatientPage {
    fn job_percent(&self, job: &Job) -> i64 {
        super::jobs::percent(job)
    }
    fn job_live(&self, job: &Job) -> bool {
        super::jobs::live(job)
    }
    fn short(&self, ts: &str) -> String {
        overview::short_time(ts)
    }
}

async fn show_patient(
    State(state): State<AppState>,
    user: PageUser,
    Path(patient_id): Path<String>,
) -> Result<HtmlTemplate<PatientPage>, PageError> {
    let mut conn = state.db.acquire().await?;
    let patient = access::authorize_patient(
        &mut conn,
        &user.user,
        &patient_id,
        PatientAction::ReadRecord,
    )
    .await?;
    let clinical = access::role_allows(user.user.role(), PatientAction::ReadClinical);
    let actor = Actor::User(&user.user.id);
    let (goals, sessions) = if clinical {
        db::audit::record(&mut conn, actor, "read", Some(&patient.id), "goal", None).await?;
        db::audit::record(&mut conn, actor, "read", Some(&patient.id), "session", None).await?;
        (
            db::goals::list_for_patient(&mut conn, &patient.id).await?,
            db::sessions::list_for_patient(&mut conn, &patient.id, 500).await?,
        )
    } else {
        (Vec::new(), Vec::new())
    };
    db::audit::record(
        &mut conn,
        actor,
        "read",
        Some(&patient.id),
        "patient",
        Some(&patient.id),
    )
    .await?;
    let now = time::OffsetDateTime::now_utc();
    let robots = robot_badges(&mut conn, &patient.id, now).await?;
    drop(conn);
    let (jobs, models) = if clinical {
        let (s, staff, p) = args(&state, &user, patient.id.clone());
        let jobs = body(api_inference::list_jobs(s, staff, p).await)?;
        let (s, staff, p) = args(&state, &user, patient.id.clone());
        let models = body(api_inference::list_models(s, staff, p).await)?;
        (jobs.into_iter().take(8).collect(), models)
    } else {
        (vec![], vec![])
    };
    let timeline = overview::timeline(&goals, &sessions, now);
    let week = overview::week_progress(&goals, &sessions, now);
    let mut sessions = sessions;
    sessions.truncate(20);
    Ok(HtmlTemplate(PatientPage {
        title: patient.display_name.clone(),
        nav: Nav::from(&user),
        can_edit_goals: may(&user, PatientAction::EditGoals),
        can_manage_robots: may(&user, PatientAction::ManageRobots),
        patient,
        clinical,
        goals,
        sessions,
        timeline,
        week,
        robots,
        jobs,
        models,
    }))
}
