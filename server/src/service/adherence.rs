//! Adherence: per day of the patient's calendar, what the goals in force planned and what was
//! done (see [`crate::reports::adherence`] for the rules).
use sqlx::AnyConnection;
use time::OffsetDateTime;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::domain::{Action, Entity, Timestamp};
use crate::error::{ApiError, Result};
use crate::plan::{local_date, local_day_end};
use crate::reports::adherence::{Adherence, VersionFact, adherence};

/// The longest window served.
pub const MAX_DAYS: u32 = 366;

/// Adherence over the `days` days ending today (1–366).
pub async fn days(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
    days: u32,
    now: OffsetDateTime,
) -> Result<Adherence> {
    if !(1..=MAX_DAYS).contains(&days) {
        return Err(ApiError::invalid("days", "days must be 1-366"));
    }
    guard
        .read(
            conn,
            PatientAction::ReadClinical,
            Action::Read,
            Entity::Report,
            Some("adherence".into()),
        )
        .await?;
    let tz = guard.patient()?.timezone.clone();
    let today = local_date(&tz, now)?;
    let first = today - time::Duration::days(i64::from(days) - 1);
    let since = local_day_end(&tz, first - time::Duration::days(1))?;
    let versions = db::goals::versions_for_patient(conn, guard.patient_id())
        .await?
        .into_iter()
        .map(|r| {
            let settings = r.version.settings()?;
            Ok(VersionFact {
                goal_id: r.version.goal_id,
                advice_set: r.advice_set,
                version: r.version.version,
                saved_at: r.version.created_at.0,
                status: r.version.status,
                sessions_per_day: settings.sessions_per_day,
                start_date: settings.start_date,
                end_date: settings.end_date,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let sessions: Vec<_> = db::sessions::starts_since(conn, guard.patient_id(), Timestamp(since))
        .await?
        .into_iter()
        .map(|(g, t)| (g, t.0))
        .collect();
    Ok(adherence(
        &tz,
        today,
        days,
        &versions,
        &sessions,
        |t| local_date(&tz, t).unwrap_or(t.date()),
        |d| local_day_end(&tz, d).unwrap_or_else(|_| d.midnight().assume_utc()),
    ))
}
