//! `/patients` and `/patients/{id}`: the staff member's patients, and one patient's goals,
//! robots and sessions.
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::routing::get;

use super::{HtmlTemplate, PageError};
use crate::auth::access::{self, PatientAction};
use crate::auth::web::PageUser;
use crate::db;
use crate::db::audit::Actor;
use crate::db::goals::Goal;
use crate::db::patients::Patient;
use crate::db::robots::Robot;
use crate::db::sessions::SessionSummary;
use crate::domain::Role;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list_patients))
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

#[derive(Template)]
#[template(path = "patients.html")]
struct PatientsPage {
    title: String,
    nav: Nav,
    patients: Vec<Patient>,
}

async fn list_patients(
    State(state): State<AppState>,
    user: PageUser,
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
    Ok(HtmlTemplate(PatientsPage {
        title: "Patients".into(),
        nav: Nav::from(&user),
        patients,
    }))
}

#[derive(Template)]
#[template(path = "patient.html")]
struct PatientPage {
    title: String,
    nav: Nav,
    patient: Patient,
    clinical: bool,
    goals: Vec<Goal>,
    sessions: Vec<SessionSummary>,
    robots: Vec<Robot>,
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
            db::sessions::list_for_patient(&mut conn, &patient.id, 50).await?,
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
    let robots = db::robots::list_for_patient(&mut conn, &patient.id).await?;
    Ok(HtmlTemplate(PatientPage {
        title: patient.display_name.clone(),
        nav: Nav::from(&user),
        patient,
        clinical,
        goals,
        sessions,
        robots,
    }))
}
