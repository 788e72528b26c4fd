//! `/patients/{id}/sessions/{session_id}`: one session as a therapist or caregiver reads it
//! (its activities in the catalogue's words, what the robot did, why it ended, the goal and
//! plan versions it ran under), and `/patients/{id}/sessions.csv`, the same export as
//! `GET /api/v1/patients/{id}/sessions` with `Accept: text/csv`, for the page's download link.
//! Both read through [`crate::service::sessions`], so they authorise and audit as the API does.
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::response::Response;
use axum::routing::get;

use super::layout::{Nav, PagePath, open};
use super::{HtmlTemplate, PageError};
use crate::api::sessions::{csv_attachment, export_filename};
use crate::auth::web::PageUser;
use crate::db::patients::Patient;
use crate::domain::{PatientId, SessionId, Timestamp};
use crate::service::sessions::{self as service, SessionDetail, end_reason_words, event_words};
use crate::service::{patients, robots};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/patients/{patient_id}/sessions/{session_id}",
            get(show_session),
        )
        .route(
            "/patients/{patient_id}/sessions.csv",
            get(download_sessions),
        )
}

/// A robot event in words at the patient's local time.
pub struct EventRow {
    pub at: String,
    pub words: &'static str,
}

#[derive(Template)]
#[template(path = "session.html")]
struct SessionPage {
    title: String,
    nav: Nav,
    patient: Patient,
    detail: SessionDetail,
    robot_name: Option<String>,
    events: Vec<EventRow>,
    end_reason: &'static str,
}

impl SessionPage {
    fn local(&self, t: &Timestamp) -> String {
        t.local_minute(&self.patient.timezone)
    }
    /// `HH:MM` on the patient's clock (the day is in the heading).
    fn clock(&self, t: &Timestamp) -> String {
        let full = self.local(t);
        full.split(' ').nth(1).unwrap_or_default().to_string()
    }
    fn active_minutes(&self) -> f64 {
        self.detail.activities.iter().map(|a| a.minutes()).sum()
    }
    fn window_minutes(&self) -> f64 {
        (self.detail.session.log.ended_at - self.detail.session.log.started_at).as_seconds_f64()
            / 60.0
    }
    fn advised_count(&self) -> usize {
        self.detail.activities.iter().filter(|a| a.advised).count()
    }
    /// Whether the goal changed since the session ran.
    fn goal_note(&self) -> String {
        match self.detail.goal_current_version {
            Some(c) if c == self.detail.session.log.goal_version => "(the current one)".into(),
            Some(c) => format!("(now version {c})"),
            None => String::new(),
        }
    }
    /// Whether the robot's plan changed since the session ran.
    fn plan_note(&self) -> String {
        match self.detail.latest_plan_version {
            Some(l) if l != self.detail.session.log.plan_version => format!("(now version {l})"),
            _ => String::new(),
        }
    }
    fn started(&self) -> String {
        self.local(&Timestamp(self.detail.session.log.started_at))
    }
    fn ended(&self) -> String {
        self.local(&Timestamp(self.detail.session.log.ended_at))
    }
}

async fn show_session(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(path): PagePath<(PatientId, SessionId)>,
) -> Result<HtmlTemplate<SessionPage>, PageError> {
    let (mut conn, guard) = open(&state, &user, path.0).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let detail = service::detail(&mut conn, &guard, path.1).await?;
    let robot_name = robots::list(&mut conn, &guard)
        .await?
        .into_iter()
        .find(|r| r.id == detail.session.robot_id)
        .map(|r| r.name);
    drop(conn);
    let events = detail
        .session
        .log
        .events
        .iter()
        .map(|e| EventRow {
            at: Timestamp(e.at).local_minute(&patient.timezone),
            words: event_words(e.kind),
        })
        .collect();
    Ok(HtmlTemplate(SessionPage {
        title: format!("Session · {}", patient.display_name),
        nav: Nav::from(&user),
        end_reason: end_reason_words(detail.session.log.end_reason),
        patient,
        detail,
        robot_name,
        events,
    }))
}

async fn download_sessions(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<Response, PageError> {
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let body = service::export_csv(&mut conn, &guard).await?;
    Ok(csv_attachment(&export_filename(patient_id), body))
}
