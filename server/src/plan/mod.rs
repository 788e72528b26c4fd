//! The robot plan: today's goal, its compiled execution graph, the ranked options for the start
//! state and the model the robot needs to re-rank offline (SPEC §5).
//!
//! A plan is computed from the database on request and published as a new version only when its
//! content changed (a goal edit, a new current model, today's goal moving on), so an unchanged
//! plan keeps its version and ETag and robots get 304s. The content hash, not a change counter,
//! decides: whatever changes what a robot would receive changes the version, nothing else does.
pub mod compile;
pub mod rank;
pub mod today;

use anyhow::Context;
use protocol::{Plan, PlanGoal, PlanModel, SessionState};
use sha2::{Digest, Sha256};
use sqlx::AnyConnection;
use time::OffsetDateTime;

use crate::db;
use crate::domain::{GoalId, GoalStatus, PatientId};
use crate::inference::engine::{CATALOGUE, stored_result};

/// A published plan with its strong ETag.
pub struct PublishedPlan {
    pub plan: Plan,
    pub etag: String,
    /// The stretch of the patient's local day it holds for (today's goal and sessions are that
    /// day's): from the day's start until the day ends or the zone's offset next changes.
    pub day: std::ops::Range<OffsetDateTime>,
}

/// The current plan of a patient, publishing a new version when its content changed.
pub async fn current_plan(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> anyhow::Result<PublishedPlan> {
    current_plan_at(conn, patient_id, OffsetDateTime::now_utc()).await
}

/// [`current_plan`] at `now`.
pub async fn current_plan_at(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    now: OffsetDateTime,
) -> anyhow::Result<PublishedPlan> {
    let (mut plan, day) = compute(conn, patient_id, now).await?;
    let content = serde_json::to_vec(&plan)?;
    let hash = hex::encode(Sha256::digest(&content));
    let goal_key = plan
        .goal
        .as_ref()
        .map(|g| (GoalId(g.goal_id), g.goal_version));
    for _ in 0..3 {
        let latest = db::plans::latest(conn, patient_id).await?;
        let version = match &latest {
            Some((v, h)) if *h == hash => *v,
            _ => {
                let next = latest.as_ref().map_or(1, |(v, _)| v + 1);
                let stored = db::plans::insert(
                    conn,
                    &db::plans::NewPlan {
                        patient_id,
                        version: next,
                        content_hash: &hash,
                        goal: goal_key,
                        model_version: plan.model.as_ref().map(|m| m.model_version),
                        plan_json: std::str::from_utf8(&content)?,
                    },
                )
                .await?;
                if !stored {
                    continue; // another request published this number first: look again
                }
                next
            }
        };
        plan.plan_version = version;
        if let Some(g) = plan.graph.as_mut() {
            g.version = version;
        }
        let etag = format!("\"p{version}-{}\"", &hash[..16]);
        return Ok(PublishedPlan { plan, etag, day });
    }
    anyhow::bail!("could not publish a plan version for patient {patient_id}")
}

/// The patient's calendar day at `now` and when it began, in the patient's time zone (UTC when
/// the zone is unknown): "sessions today" means the patient's today, not the server's.
pub fn local_day(
    timezone: &str,
    now: OffsetDateTime,
) -> anyhow::Result<(time::Date, OffsetDateTime)> {
    let today = local_date(timezone, now)?;
    Ok((today, local_day_start(timezone, today)?))
}

fn zone(timezone: &str) -> jiff::tz::TimeZone {
    jiff::tz::TimeZone::get(timezone).unwrap_or(jiff::tz::TimeZone::UTC)
}

/// The patient's calendar date at moment `t` (UTC when the zone is unknown).
pub fn local_date(timezone: &str, t: OffsetDateTime) -> anyhow::Result<time::Date> {
    let d = jiff::Timestamp::from_second(t.unix_timestamp())?
        .to_zoned_datetime(zone(timezone))
        .date();
    Ok(time::Date::from_calendar_date(
        i32::from(d.year()),
        time::Month::try_from(d.month() as u8)?,
        d.day() as u8,
    )?)
}

fn civil(date: time::Date) -> anyhow::Result<jiff::civil::Date> {
    Ok(jiff::civil::Date::new(
        i16::try_from(date.year())?,
        i8::try_from(u8::from(date.month()))?,
        i8::try_from(date.day())?,
    )?)
}

fn from_jiff(t: jiff::Timestamp) -> anyhow::Result<OffsetDateTime> {
    Ok(OffsetDateTime::from_unix_timestamp(t.as_second())?)
}

/// When the patient's calendar day `date` begins: its first moment in the zone (jiff's start of
/// day: the earlier of two midnights, the end of a gap that skips midnight or the whole date).
fn local_day_start(timezone: &str, date: time::Date) -> anyhow::Result<OffsetDateTime> {
    from_jiff(civil(date)?.to_zoned_datetime(zone(timezone))?.timestamp())
}

/// When the patient's calendar day `date` ends: the last time the next day begins. A zone whose
/// clocks go back across midnight (America/St_Johns went back at 00:01 before 2011) has two
/// midnights, and the local date steps back to `date` between them; ending at the later one
/// keeps every moment whose local date is `date` inside `[start, end)`.
pub fn local_day_end(timezone: &str, date: time::Date) -> anyhow::Result<OffsetDateTime> {
    let next = date.next_day().context("the last date")?;
    let midnight = civil(next)?.to_datetime(jiff::civil::Time::midnight());
    let ambiguous = zone(timezone).to_ambiguous_timestamp(midnight);
    match ambiguous.offset() {
        jiff::tz::AmbiguousOffset::Fold { .. } => from_jiff(ambiguous.later()?),
        _ => local_day_start(timezone, next),
    }
}

/// The stretch of time around `now` in which the patient's date stays the one at `now`: a plan
/// computed at `now` holds for it. Within one offset of the zone the date only moves forward, at
/// midnight; across an offset change it can step back (a clock going back over midnight), so the
/// stretch also ends at the zone's next offset change (a plan cache recomputes there, twice a
/// year at most) and starts no earlier than its last one.
pub fn date_holds(
    timezone: &str,
    now: OffsetDateTime,
) -> anyhow::Result<std::ops::Range<OffsetDateTime>> {
    let zone = zone(timezone);
    let ts = jiff::Timestamp::from_second(now.unix_timestamp())?;
    let local = ts.to_zoned_datetime(zone.clone());
    let offset = local.offset();
    let midnight =
        |d: jiff::civil::Date| offset.to_timestamp(d.to_datetime(jiff::civil::Time::midnight()));
    let mut start = midnight(local.date())?;
    let just_after = ts.checked_add(jiff::SignedDuration::from_nanos(1))?;
    if let Some(change) = zone.preceding(just_after).next() {
        start = start.max(change.timestamp());
    }
    let mut end = midnight(local.date().tomorrow()?)?;
    if let Some(change) = zone.following(ts).next() {
        end = end.min(change.timestamp());
    }
    Ok(from_jiff(start)?..from_jiff(end)?)
}

/// The plan's content at `now` (version 0: `current_plan` numbers it) and the patient's local
/// day it holds for.
async fn compute(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    now: OffsetDateTime,
) -> anyhow::Result<(Plan, std::ops::Range<OffsetDateTime>)> {
    let patient = db::patients::get(conn, patient_id)
        .await?
        .context("patient missing")?;
    // Ranked as the whole catalogue (so retiring an option never leaves the MDP without a
    // group's variant), offered as what is not retired.
    let entries = db::catalogue::list_options(conn, CATALOGUE).await?;
    let offered = db::catalogue::list_offered(conn, CATALOGUE).await?;
    let (today, day_start) = local_day(&patient.timezone, now)?;
    let day = date_holds(&patient.timezone, now)?;
    let midnight = db::timestamp(day_start);
    let mut candidates = vec![];
    let goals = if patient.archived_at.is_some() {
        vec![]
    } else {
        db::goals::list_for_patient(conn, patient_id).await?
    };
    for g in goals.iter().filter(|g| g.status == GoalStatus::Active) {
        let s = g.current.settings()?;
        candidates.push(today::GoalForToday {
            id: g.id,
            priority: s.priority,
            sessions_per_day: s.sessions_per_day,
            done_today: db::plans::sessions_since(conn, g.id, &midnight).await?,
            starts_on: s.start_date,
            ends_on: s.end_date,
        });
    }
    let chosen = today::todays_goal(&candidates, today).cloned();
    let model_row = db::models::current(conn, patient_id).await?;
    let model = model_row.as_ref().map(stored_result);
    let (mut goal, mut graph, mut ranking, mut plan_model) = (None, None, vec![], None);
    if let Some(choice) = chosen {
        let g = goals
            .iter()
            .find(|g| g.id == choice.id)
            .context("chosen goal")?;
        let set = db::advice_sets::get(conn, &g.advice_set)
            .await?
            .context("advice set missing")?;
        let s = g.current.settings()?;
        graph = Some(compile::compile(
            &compile::GoalTemplate {
                patient_name: patient.display_name.clone(),
                advice_text: s.advice_text.clone(),
                session_length_s: s.session_length_s,
                break_time_s: s.break_time_s,
            },
            0,
        )?);
        if let (Some(m), Some(row)) = (&model, &model_row) {
            // The version's ranking θ: the recent model's when its drift check found a change.
            let ranking = crate::inference::drift::ranking_theta(conn, row).await?;
            plan_model = Some(PlanModel {
                model_version: row.summary.version,
                estimator: m.estimator.as_str().to_string(),
                feature_names: m.feature_names.clone(),
                k: ranking.k_of(&g.advice_set),
                theta: ranking.theta,
            });
        }
        let plan_goal = PlanGoal {
            goal_id: g.id.0,
            goal_version: g.current_version,
            advice_set: g.advice_set.clone(),
            target_groups: set.target_groups.clone(),
            advice_text: s.advice_text.clone(),
            session_length_s: s.session_length_s,
            break_time_s: s.break_time_s,
            sessions_per_day: s.sessions_per_day,
            sessions_done_today: choice.done_today,
            steering: s.steering.into(),
        };
        ranking = rank::rank(
            &entries,
            &offered,
            &plan_goal,
            plan_model.as_ref(),
            &SessionState::default(),
        )?;
        goal = Some(plan_goal);
    }
    let plan = Plan {
        plan_version: 0,
        patient_id: patient.id.0,
        goal,
        graph,
        ranking,
        model: plan_model,
        catalogue: offered,
    };
    Ok((plan, day))
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::{date, datetime};

    #[test]
    fn the_day_is_the_patients_local_day() {
        // 23:30 UTC on 13 December is already 14 December in Amsterdam (UTC+1 in winter).
        let now = datetime!(2026-12-13 23:30 UTC);
        let (today, start) = local_day("Europe/Amsterdam", now).unwrap();
        assert_eq!(today, date!(2026 - 12 - 14));
        assert_eq!(start, datetime!(2026-12-13 23:00 UTC));
        let (today, start) = local_day("America/New_York", now).unwrap();
        assert_eq!(today, date!(2026 - 12 - 13));
        assert_eq!(start, datetime!(2026-12-13 05:00 UTC));
    }

    #[test]
    fn a_clock_going_back_over_midnight_keeps_the_day_and_ends_the_plans_stretch() {
        // St John's went back from 00:01 NDT (02:31 UTC) to 23:01 NST on 29 October 2000: local
        // 29 October began at 02:30 UTC, and from 02:31 UTC it was 28 October again until 03:30.
        let tz = "America/St_Johns";
        let t = datetime!(2000-10-29 02:31 UTC);
        let (today, _) = local_day(tz, t).unwrap();
        assert_eq!(today, date!(2000 - 10 - 28));
        assert_eq!(
            local_day_end(tz, today).unwrap(),
            datetime!(2000-10-29 03:30 UTC)
        );
        assert_eq!(
            date_holds(tz, t).unwrap(),
            t..datetime!(2000-10-29 03:30 UTC)
        );
        // A plan of 28 October computed before the first midnight holds until it.
        let before = datetime!(2000-10-28 12:00 UTC);
        assert_eq!(
            date_holds(tz, before).unwrap().end,
            datetime!(2000-10-29 02:30 UTC)
        );
        // In the minute of the first midnight the date is 29 October, but only until 02:31.
        let t = datetime!(2000-10-29 02:30:30 UTC);
        assert_eq!(local_date(tz, t).unwrap(), date!(2000 - 10 - 29));
        assert_eq!(
            date_holds(tz, t).unwrap(),
            datetime!(2000-10-29 02:30 UTC)..datetime!(2000-10-29 02:31 UTC)
        );
        // An ordinary day holds from its start to its end.
        assert_eq!(
            date_holds("Europe/Amsterdam", datetime!(2026-12-13 23:30 UTC)).unwrap(),
            datetime!(2026-12-13 23:00 UTC)..datetime!(2026-12-14 23:00 UTC)
        );
    }

    #[test]
    fn an_unknown_zone_falls_back_to_utc() {
        let now = datetime!(2026-12-13 23:30 UTC);
        assert_eq!(
            local_day("Mars/Olympus", now).unwrap(),
            (date!(2026 - 12 - 13), datetime!(2026-12-13 00:00 UTC))
        );
    }
}
