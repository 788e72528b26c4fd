//! Reports (SPEC §6) for the patient's therapists and caregivers: preferences in words,
//! motivation per goal (K), capability per body-part group, and the model-quality series.
//! Each read is authorised by the guard and audited as a `report` naming which.
use std::collections::BTreeMap;

use serde::Serialize;
use sqlx::AnyConnection;

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::db;
use crate::domain::{Action, Entity, PatientId};
use crate::error::Result;
use crate::inference::engine::{CATALOGUE, stored_result};
use crate::reports::capability::{
    ActivityFacts, CapabilityReport, SessionFacts, capability_report,
};
use crate::reports::certainty;
use crate::reports::preference::{PreferenceReport, model_preference_report};
use orirl::uncertainty::LEVEL;

/// How many likes and dislikes the preference report names.
const STRONGEST: usize = 4;

/// The role rule and the audit row of reading one report: the care reports are clinical reads,
/// the model's quality a diagnostic one (therapists).
async fn open(conn: &mut AnyConnection, guard: &PatientGuard, report: &str) -> Result<()> {
    let action = if report == "quality" {
        PatientAction::ReadDiagnostics
    } else {
        PatientAction::ReadClinical
    };
    guard
        .read(
            conn,
            action,
            Action::Read,
            Entity::Report,
            Some(report.to_string()),
        )
        .await
}

/// The preference report, or `model_version: null` before the first model.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PreferencesView {
    pub model_version: Option<i64>,
    pub estimator: Option<String>,
    #[schema(value_type = Option<Object>)]
    pub report: Option<PreferenceReport>,
}

/// The preference report of the current model.
pub async fn preferences(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
) -> Result<PreferencesView> {
    open(conn, guard, "preferences").await?;
    let Some(row) = db::models::current(conn, guard.patient_id()).await? else {
        return Ok(PreferencesView {
            model_version: None,
            estimator: None,
            report: None,
        });
    };
    Ok(PreferencesView {
        model_version: Some(row.summary.version),
        estimator: Some(row.summary.estimator.clone()),
        report: Some(model_preference_report(stored_result(&row), STRONGEST)),
    })
}

/// K of one goal.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct GoalMotivation {
    pub goal_id: crate::domain::GoalId,
    pub advice_set: String,
    pub advice_set_title: String,
    pub status: crate::domain::GoalStatus,
    /// Learned motivation k (1 = the prior; `None` when no session under this advice set was seen).
    pub k: Option<f64>,
    /// In words, without the number (caregivers read it), with how sure when the model
    /// version has an uncertainty ("follows this advice strongly — fairly sure").
    pub summary: String,
    /// k's 90 % interval (`None` without a model, or for a version stored without uncertainty).
    pub k_interval: Option<[f64; 2]>,
}

/// Motivation per goal.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct MotivationView {
    pub model_version: Option<i64>,
    pub goals: Vec<GoalMotivation>,
}

fn motivation_words(k: Option<f64>) -> String {
    match k {
        None => "not enough sessions under this advice yet".into(),
        Some(k) if k >= 1.5 => "follows this advice strongly".into(),
        Some(k) if k >= 0.75 => "follows this advice".into(),
        Some(k) if k > 0.25 => "follows this advice only a little".into(),
        Some(_) => "does not follow this advice".into(),
    }
}

/// Motivation per goal under the current model.
pub async fn motivation(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<MotivationView> {
    open(conn, guard, "motivation").await?;
    let patient = guard.patient_id();
    let row = db::models::current(conn, patient).await?;
    let k: BTreeMap<String, f64> = match &row {
        Some(r) => stored_result(r).k.clone(),
        None => BTreeMap::new(),
    };
    let uncertainty = row
        .as_ref()
        .and_then(|r| stored_result(r).uncertainty.as_ref());
    let mut goals = vec![];
    for g in db::goals::list_for_patient(conn, patient).await? {
        let title = db::advice_sets::get(conn, &g.advice_set)
            .await?
            .map_or_else(|| g.advice_set.clone(), |a| a.title);
        let kk = k.get(&g.advice_set).copied();
        let interval = kk
            .and(uncertainty)
            .and_then(|u| u.k.iter().find(|i| i.key == g.advice_set));
        let mut summary = motivation_words(kk);
        if let Some(iv) = interval {
            let sure = certainty::same_words(iv, |k| motivation_words(Some(k)));
            summary = format!("{summary} — {}", sure.words());
        }
        goals.push(GoalMotivation {
            goal_id: g.id,
            advice_set: g.advice_set,
            advice_set_title: title,
            status: g.status,
            k: kk,
            summary,
            k_interval: interval.map(|iv| {
                let (lo, hi) = iv.bounds(LEVEL);
                [lo, hi]
            }),
        });
    }
    Ok(MotivationView {
        model_version: row.map(|r| r.summary.version),
        goals,
    })
}

/// The capability report: activity per body-part group and week, with trends and flags.
pub async fn capability(
    conn: &mut AnyConnection,
    guard: &PatientGuard,
) -> Result<CapabilityReport> {
    open(conn, guard, "capability").await?;
    let timezone = guard.patient()?.timezone.clone();
    Ok(capability_of(conn, guard.patient_id(), &timezone).await?)
}

async fn capability_of(
    conn: &mut AnyConnection,
    patient_id: PatientId,
    timezone: &str,
) -> anyhow::Result<CapabilityReport> {
    let options = db::catalogue::list_options(conn, CATALOGUE).await?;
    let mut groups: Vec<String> = vec![];
    for o in &options {
        if !groups.contains(&o.group) {
            groups.push(o.group.clone());
        }
    }
    let mut targets: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut facts = vec![];
    for s in db::sessions::list_stored_for_patient(conn, patient_id).await? {
        if !targets.contains_key(&s.advice_set) {
            let t = db::advice_sets::get(conn, &s.advice_set)
                .await?
                .map(|a| a.target_groups)
                .unwrap_or_default();
            targets.insert(s.advice_set.clone(), t);
        }
        facts.push(SessionFacts {
            started_at: s.log.started_at,
            local_date: crate::plan::local_date(timezone, s.log.started_at)?,
            target_groups: targets[&s.advice_set].clone(),
            activities: s
                .log
                .activities
                .iter()
                .filter_map(|a| {
                    let o = options.iter().find(|o| o.id == a.option)?;
                    Some(ActivityFacts {
                        group: o.group.clone(),
                        standing: o.variant == "standing",
                        duration_s: a.duration_s,
                    })
                })
                .collect(),
        });
    }
    Ok(capability_report(&groups, &facts))
}

/// The data of the thesis's three quality plots for the current model.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct QualityView {
    pub model_version: Option<i64>,
    /// Fig. 5.3: squared error of the predicted session duration, by sessions seen.
    #[schema(value_type = Vec<Object>)]
    pub prediction: Vec<orirl::prediction::PredictionPoint>,
    /// Fig. 5.4: MSE of θ to the final θ, by iteration.
    #[schema(value_type = Vec<Vec<f64>>)]
    pub theta_convergence: Vec<(usize, f64)>,
    /// Fig. 5.5: mean NLL per action by iteration, per advice set.
    // `(iteration, nll)` pairs; utoipa would describe the tuple with an invalid `items` list.
    #[schema(value_type = Object)]
    pub nll_by_task: BTreeMap<String, Vec<(usize, f64)>>,
}

/// The quality series of the current model.
pub async fn quality(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<QualityView> {
    open(conn, guard, "quality").await?;
    Ok(quality_of(conn, guard.patient_id()).await?)
}

async fn quality_of(
    conn: &mut AnyConnection,
    patient_id: PatientId,
) -> anyhow::Result<QualityView> {
    let Some(row) = db::models::current(conn, patient_id).await? else {
        return Ok(QualityView {
            model_version: None,
            prediction: vec![],
            theta_convergence: vec![],
            nll_by_task: BTreeMap::new(),
        });
    };
    let result = stored_result(&row);
    let mut nll_by_task: BTreeMap<String, Vec<(usize, f64)>> = BTreeMap::new();
    for it in &result.iterations {
        for (task, nll) in &it.nll.per_task {
            nll_by_task
                .entry(task.clone())
                .or_default()
                .push((it.iteration, nll.mean_per_action));
        }
    }
    Ok(QualityView {
        model_version: Some(row.summary.version),
        prediction: row.prediction.0.clone(),
        theta_convergence: result
            .iterations
            .iter()
            .map(|it| (it.iteration, it.mse_to_final))
            .collect(),
        nll_by_task,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motivation_is_said_in_words_without_the_models_number() {
        assert_eq!(motivation_words(Some(2.85)), "follows this advice strongly");
        assert_eq!(motivation_words(Some(0.1)), "does not follow this advice");
        for k in [None, Some(0.5), Some(1.0), Some(3.0)] {
            let w = motivation_words(k);
            assert!(
                !w.contains("k =") && !w.chars().any(|c| c.is_ascii_digit()),
                "{w}"
            );
        }
    }
}
