//! Which advice set to schedule next (issue 16): from the current model version's stored
//! figures, each advice set's expected narrowing of the model's uncertainty from one more
//! session under it, and the suggestion in words. A read of the model's workings: therapists.
use orirl::uncertainty::{NextSession, QuantityChange};
use serde::Serialize;
use sqlx::AnyConnection;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::domain::{Action, Entity, GoalStatus};
use crate::error::Result;
use crate::inference::engine::stored_result;

/// One advice set's figures.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct AdviceTeaching {
    pub advice_set: String,
    pub title: String,
    /// Expected information gain of one more session under it (nats) on every advice set's
    /// motivation k and every targeted group's appeal.
    pub information_gain: f64,
    /// The share (0–1) by which those quantities' typical uncertainty (geometric-mean standard
    /// deviation) is expected to shrink.
    pub sd_shrink: f64,
    /// Its own quantities (`k.<advice set>`, `group.<group>`): standard deviation now and after.
    #[schema(value_type = Vec<Object>)]
    pub own: Vec<QuantityChange>,
    /// Whether a running or paused goal of the patient uses it (so it can be scheduled).
    pub schedulable: bool,
}

/// The suggestion, or `suggestion: null` (no model yet, a version stored before these figures,
/// or no goal to schedule).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct NextAdviceView {
    pub model_version: Option<i64>,
    /// The schedulable advice set expected to teach the model most.
    pub suggestion: Option<AdviceTeaching>,
    /// The suggestion in words, with its figure.
    pub words: String,
    /// Every advice set judged, the most informative first.
    pub advice: Vec<AdviceTeaching>,
    /// Sessions the model simulated per advice set for the figures.
    pub sessions_simulated: usize,
}

/// "23 %".
fn percent(share: f64) -> String {
    format!("{:.0} %", 100.0 * share)
}

/// The suggestion in words.
pub fn suggestion_words(best: Option<&AdviceTeaching>, advice: &[AdviceTeaching]) -> String {
    let Some(best) = best else {
        return "No suggestion yet: the next model will say which advice teaches it most.".into();
    };
    let mut words = format!(
        "Schedule “{}” next: one more session under it is expected to narrow the model's uncertainty \
         about the patient's motivation and liked body parts by {}",
        best.title,
        percent(best.sd_shrink)
    );
    let others: Vec<&AdviceTeaching> = advice
        .iter()
        .filter(|a| a.schedulable && a.advice_set != best.advice_set)
        .collect();
    if let Some(next) = others.first() {
        words.push_str(&format!(
            ", the most of the patient's {} advice sets (next: “{}”, {})",
            others.len() + 1,
            next.title,
            percent(next.sd_shrink)
        ));
    }
    if let Some(k) = best
        .own
        .iter()
        .find(|q| q.key == format!("k.{}", best.advice_set))
        .filter(|q| q.sd_before > 0.0)
    {
        words.push_str(&format!(
            "; the uncertainty about how well the patient follows it would shrink by {}",
            percent(1.0 - k.sd_after / k.sd_before)
        ));
    }
    words.push('.');
    words
}

/// The figures of the patient's current model.
pub async fn next_advice(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<NextAdviceView> {
    guard.allow(PatientAction::ReadDiagnostics)?;
    let patient = guard.patient_id();
    let row = db::models::current(conn, patient).await?;
    guard
        .audit(
            conn,
            Action::Read,
            Entity::Model,
            Some(format!(
                "{}/next-advice",
                row.as_ref().map_or(0, |r| r.summary.version)
            )),
        )
        .await?;
    let goals = db::goals::list_for_patient(conn, patient).await?;
    let next: Option<&NextSession> = row
        .as_ref()
        .and_then(|r| stored_result(r).next_session.as_ref());
    let mut advice = Vec::new();
    for a in next.map_or(&[][..], |n| &n.advice[..]) {
        let title = db::advice_sets::get(conn, &a.advice_set)
            .await?
            .map_or_else(|| a.advice_set.clone(), |s| s.title);
        let schedulable = goals.iter().any(|g| {
            g.advice_set == a.advice_set
                && matches!(g.status, GoalStatus::Active | GoalStatus::Paused)
        });
        advice.push(AdviceTeaching {
            advice_set: a.advice_set.clone(),
            title,
            information_gain: a.information_gain,
            sd_shrink: a.sd_shrink,
            own: a.own.clone(),
            schedulable,
        });
    }
    let suggestion = advice.iter().find(|a| a.schedulable).cloned();
    let sessions_simulated = next.map_or(0, |n| n.sessions_simulated);
    Ok(NextAdviceView {
        model_version: row.as_ref().map(|r| r.summary.version),
        words: suggestion_words(suggestion.as_ref(), &advice),
        suggestion,
        advice,
        sessions_simulated,
    })
}
