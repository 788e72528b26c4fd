//! `/patients/{id}/report`: the caregiver's printable report — preferences in words with a bar
//! chart of the strongest weights, motivation per goal (K), capability per body-part group with
//! weekly trend charts and flags, and the three model-quality plots. The data comes from the
//! reports service (the API's own calls: same authorisation, same audit rows); the charts are server-side SVG.
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::routing::get;

use super::layout::{Nav, PagePath, open};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::charts::bars::{Bar, bar_chart};
use crate::charts::line::{LineChart, Series, line_chart};
use crate::db::patients::Patient;
use crate::domain::PatientId;
use crate::reports::capability::{CapabilityReport, GroupCapability};
use crate::service::patients;
use crate::service::reports::{self as service, MotivationView, PreferencesView, QualityView};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/patients/{patient_id}/report", get(show_report))
}

/// How many weights the bar chart shows.
const BARS: usize = 8;

/// One body-part group's card.
pub struct GroupCard {
    pub g: GroupCapability,
    pub chart: String,
    pub standing_pct: Option<i64>,
    pub shift_pct: Option<i64>,
}

#[derive(Template)]
#[template(path = "report.html")]
struct ReportPage {
    title: String,
    nav: Nav,
    patient: Patient,
    prefs: PreferencesView,
    prefs_chart: String,
    motivation: MotivationView,
    motivation_chart: String,
    capability: CapabilityReport,
    groups: Vec<GroupCard>,
    quality: QualityView,
    prediction_chart: String,
    theta_chart: String,
    nll_chart: String,
    generated_at: String,
}

fn preference_chart(p: &PreferencesView) -> String {
    let Some(r) = &p.report else {
        return String::new();
    };
    let mut all = r.all.clone();
    all.sort_by(|a, b| b.weight.abs().total_cmp(&a.weight.abs()));
    let bars: Vec<Bar> = all
        .into_iter()
        .take(BARS)
        .map(|s| Bar {
            label: s.text,
            value: s.weight,
        })
        .collect();
    bar_chart(
        "Strongest preference weights",
        &bars,
        ("◀ dislikes", "likes ▶"),
    )
}

fn motivation_chart(m: &MotivationView) -> String {
    let bars: Vec<Bar> = m
        .goals
        .iter()
        .filter_map(|g| {
            Some(Bar {
                label: g.advice_set_title.clone(),
                value: g.k?,
            })
        })
        .collect();
    bar_chart(
        "Motivation k per goal",
        &bars,
        ("", "follows the advice more ▶"),
    )
}

fn group_card(weeks: &[String], g: GroupCapability) -> GroupCard {
    let chart = line_chart(&LineChart {
        title: &format!("{} activities per week", g.group),
        x_label: "week starting",
        y_label: "activities",
        series: vec![Series {
            label: String::new(),
            points: g
                .weekly_count
                .iter()
                .enumerate()
                .map(|(i, c)| (i as f64, Some(*c as f64)))
                .collect(),
        }],
        x_categories: Some(
            weeks
                .iter()
                .map(|w| w.get(5..).unwrap_or(w).to_string())
                .collect(),
        ),
        y_from_zero: true,
    });
    GroupCard {
        standing_pct: g.standing_share.map(|s| (s * 100.0).round() as i64),
        shift_pct: g.standing_shift.map(|s| (s * 100.0).round() as i64),
        chart,
        g,
    }
}

fn quality_charts(q: &QualityView) -> (String, String, String) {
    let mut tasks: Vec<String> = q.prediction.iter().map(|p| p.task.clone()).collect();
    tasks.sort();
    tasks.dedup();
    let prediction = line_chart(&LineChart {
        title: "Prediction error by sessions seen",
        x_label: "sessions learned from",
        y_label: "squared error (s²)",
        series: tasks
            .iter()
            .map(|t| Series {
                label: t.clone(),
                points: q
                    .prediction
                    .iter()
                    .filter(|p| &p.task == t)
                    .map(|p| (p.n as f64, Some(p.squared_error)))
                    .collect(),
            })
            .collect(),
        x_categories: None,
        y_from_zero: true,
    });
    let theta = line_chart(&LineChart {
        title: "θ convergence by iteration",
        x_label: "iteration",
        y_label: "MSE to final θ",
        series: vec![Series {
            label: String::new(),
            points: q
                .theta_convergence
                .iter()
                .map(|(i, v)| (*i as f64, Some(*v)))
                .collect(),
        }],
        x_categories: None,
        y_from_zero: true,
    });
    let nll = line_chart(&LineChart {
        title: "NLL by iteration per task",
        x_label: "iteration",
        y_label: "mean NLL per action",
        series: q
            .nll_by_task
            .iter()
            .map(|(task, pts)| Series {
                label: task.clone(),
                points: pts.iter().map(|(i, v)| (*i as f64, Some(*v))).collect(),
            })
            .collect(),
        x_categories: None,
        y_from_zero: false,
    });
    (prediction, theta, nll)
}

async fn show_report(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<HtmlTemplate<ReportPage>, PageError> {
    // One connection, one authorisation, one audit row per thing shown.
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let prefs = service::preferences(&mut conn, &guard).await?;
    let motivation = service::motivation(&mut conn, &guard).await?;
    let mut capability = service::capability(&mut conn, &guard).await?;
    let quality = service::quality(&mut conn, &guard).await?;
    drop(conn);
    let groups = std::mem::take(&mut capability.groups)
        .into_iter()
        .map(|g| group_card(&capability.weeks, g))
        .collect();
    let (prediction_chart, theta_chart, nll_chart) = quality_charts(&quality);
    Ok(HtmlTemplate(ReportPage {
        title: format!("Report · {}", patient.display_name),
        nav: Nav::from(&user),
        prefs_chart: preference_chart(&prefs),
        motivation_chart: motivation_chart(&motivation),
        generated_at: crate::db::now().minute(),
        patient,
        prefs,
        motivation,
        capability,
        groups,
        quality,
        prediction_chart,
        theta_chart,
        nll_chart,
    }))
}
