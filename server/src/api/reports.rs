//! `/patients/{id}/reports/*`: preference, motivation, capability and model-quality reports
//! (SPEC §6), for the patient's therapists and caregivers.
use std::collections::BTreeMap;

use axum::Router;
use axum::extract::{Path, State};
use axum::routing::get;
use serde::Serialize;
use sqlx::SqliteConnection;

use crate::auth::Staff;
use crate::auth::access::read_clinical;
use crate::db;
use crate::db::users::User;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::inference::engine::{CATALOGUE, stored_result};
use crate::reports::capability::{
    ActivityFacts, CapabilityReport, SessionFacts, capability_report,
};
use crate::reports::preference::{PreferenceReport, preference_report};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/patients/{patient_id}/reports/preferences",
            get(get_preferences),
        )
        .route(
            "/patients/{patient_id}/reports/motivation",
            get(get_motivation),
        )
        .route(
            "/patients/{patient_id}/reports/capability",
            get(get_capability),
        )
        .route("/patients/{patient_id}/reports/quality", get(get_quality))
}

/// How many likes and dislikes the preference report names.
const STRONGEST: usize = 4;

async fn authorize(
    conn: &mut SqliteConnection,
    user: &User,
    patient_id: &str,
    report: &str,
) -> Result<()> {
    read_clinical(conn, user, patient_id, "read", "report", Some(report)).await?;
    Ok(())
}

/// The preference report, or `model_version: null` before the first model.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PreferencesView {
    pub model_version: Option<i64>,
    pub estimator: Option<String>,
    #[schema(value_type = Option<Object>)]
    pub report: Option<PreferenceReport>,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/preferences", tag = "reports",
    responses((status = 200, body = PreferencesView), (status = 404)))]
pub async fn get_preferences(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<PreferencesView>> {
    let mut conn = state.db.acquire().await?;
    authorize(&mut conn, &user, &patient_id, "preferences").await?;
    let Some(row) = db::models::current(&mut conn, &patient_id).await? else {
        return Ok(ApiJson(PreferencesView {
            model_version: None,
            estimator: None,
            report: None,
        }));
    };
    let result = stored_result(&row)?;
    let theta: Vec<(String, f64)> = result
        .feature_names
        .iter()
        .cloned()
        .zip(result.theta.iter().copied())
        .collect();
    Ok(ApiJson(PreferencesView {
        model_version: Some(row.version),
        estimator: Some(row.estimator.clone()),
        report: Some(preference_report(&theta, STRONGEST)),
    }))
}

/// K of one goal.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct GoalMotivation {
    pub goal_id: String,
    pub advice_set: String,
    pub advice_set_title: String,
    pub status: String,
    /// Learned motivation k (1 = the prior; `None` when no session under this advice set was seen).
    pub k: Option<f64>,
    /// In words.
    pub summary: String,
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
        Some(k) if k >= 1.5 => format!("follows this advice strongly (k = {k:.2})"),
        Some(k) if k >= 0.75 => format!("follows this advice (k = {k:.2})"),
        Some(k) if k > 0.25 => format!("follows this advice only a little (k = {k:.2})"),
        Some(k) => format!("does not follow this advice (k = {k:.2})"),
    }
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/motivation", tag = "reports",
    responses((status = 200, body = MotivationView), (status = 404)))]
pub async fn get_motivation(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<MotivationView>> {
    let mut conn = state.db.acquire().await?;
    authorize(&mut conn, &user, &patient_id, "motivation").await?;
    let row = db::models::current(&mut conn, &patient_id).await?;
    let k: BTreeMap<String, f64> = match &row {
        Some(r) => stored_result(r)?.k,
        None => BTreeMap::new(),
    };
    let mut goals = vec![];
    for g in db::goals::list_for_patient(&mut conn, &patient_id).await? {
        let title = db::advice_sets::get(&mut conn, &g.advice_set)
            .await?
            .map_or_else(|| g.advice_set.clone(), |a| a.title);
        let kk = k.get(&g.advice_set).copied();
        goals.push(GoalMotivation {
            goal_id: g.id,
            advice_set: g.advice_set,
            advice_set_title: title,
            status: g.status,
            k: kk,
            summary: motivation_words(kk),
        });
    }
    Ok(ApiJson(MotivationView {
        model_version: row.map(|r| r.version),
        goals,
    }))
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/capability", tag = "reports",
    responses((status = 200, body = Object), (status = 404)))]
pub async fn get_capability(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<CapabilityReport>> {
    let mut conn = state.db.acquire().await?;
    authorize(&mut conn, &user, &patient_id, "capability").await?;
    Ok(ApiJson(capability(&mut conn, &patient_id).await?))
}

/// The capability report of a patient (also used by the pages).
pub async fn capability(
    conn: &mut SqliteConnection,
    patient_id: &str,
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

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/reports/quality", tag = "reports",
    responses((status = 200, body = QualityView), (status = 404)))]
pub async fn get_quality(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<QualityView>> {
    let mut conn = state.db.acquire().await?;
    authorize(&mut conn, &user, &patient_id, "quality").await?;
    Ok(ApiJson(quality(&mut conn, &patient_id).await?))
}

/// The quality series of a patient's current model (also used by the pages).
pub async fn quality(conn: &mut SqliteConnection, patient_id: &str) -> anyhow::Result<QualityView> {
    let Some(row) = db::models::current(conn, patient_id).await? else {
        return Ok(QualityView {
            model_version: None,
            prediction: vec![],
            theta_convergence: vec![],
            nll_by_task: BTreeMap::new(),
        });
    };
    let result = stored_result(&row)?;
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
        model_version: Some(row.version),
        prediction: serde_json::from_str(&row.prediction_json)?,
        theta_convergence: result
            .iterations
            .iter()
            .map(|it| (it.iteration, it.mse_to_final))
            .collect(),
        nll_by_task,
    })
}
