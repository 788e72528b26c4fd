//! `/patients/{id}/report`: the caregiver's printable report — preferences in words with a bar
//! chart of how much more often each thing is picked, motivation per goal, capability per
//! body-part group with weekly trend charts and flags, and (for therapists only) the
//! model-quality plots with what they mean. The data comes from the reports service (the API's
//! own calls: same authorisation, same audit rows); the charts are server-side SVG.
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::routing::get;

use super::layout::{Nav, PagePath, open};
use super::words::{self, AdviceTitles};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::charts::Frame;
use crate::charts::bars::{Bar, bar_chart};
use crate::charts::line::{LineChart, Series, YAxis, line_chart};
use crate::db::patients::Patient;
use crate::domain::{PatientId, Role, Timestamp};
use crate::reports::capability::{CapabilityReport, GroupCapability};
use crate::reports::group_name_words;
use crate::reports::preference::times;
use crate::service::reports::{self as service, MotivationView, PreferencesView, QualityView};
use crate::service::{catalogue, patients};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/patients/{patient_id}/report", get(show_report))
}

/// How many weights the bar chart shows.
const BARS: usize = 8;

/// One body-part group's card.
pub struct GroupCard {
    pub g: GroupCapability,
    /// The group in words ("wrist", "toe and foot").
    pub name: String,
    /// The weekly trend, or a sentence saying why there is none.
    pub chart: String,
    pub standing_pct: Option<i64>,
    pub shift_pct: Option<i64>,
    pub mean_length: Option<String>,
}

#[derive(Template)]
#[template(path = "report.html")]
struct ReportPage {
    title: String,
    nav: Nav,
    patient: Patient,
    /// Therapists also see the model's numbers and its quality plots.
    therapist: bool,
    prefs: PreferencesView,
    prefs_chart: String,
    motivation: MotivationView,
    motivation_chart: String,
    capability: CapabilityReport,
    groups: Vec<GroupCard>,
    quality: Option<QualityView>,
    prediction_chart: String,
    theta_chart: String,
    nll_chart: String,
    generated_at: String,
    /// Whether the patient's choices changed recently (words; numbers for therapists).
    drift: Option<crate::reports::drift::DriftFlag>,
    /// "14 Dec" when the newest week of the charts is not over yet (its counts still grow).
    week_in_progress: Option<String>,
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
            // The length is the log of the choice ratio, so 3× and 1/3 are equally long.
            value: s.factor.ln().copysign(s.weight),
            value_label: times(s.factor).trim_start_matches("about ").to_string(),
            label: s.label,
        })
        .collect();
    bar_chart(
        "How much more or less often each is picked",
        "how many times as likely the patient is to pick each, against its alternative, when both are offered",
        &bars,
        ("◀ picked less often", "picked more often ▶"),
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
                value_label: String::new(),
            })
        })
        .collect();
    bar_chart(
        "How strongly each advice is followed",
        "the learned motivation per goal; 1 is the starting assumption",
        &bars,
        ("", "follows the advice more ▶"),
    )
}

/// "2026-11-02" as "2 Nov".
fn week_label(iso: &str) -> String {
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let mut parts = iso.split('-').skip(1);
    match (
        parts.next().and_then(|m| m.parse::<usize>().ok()),
        parts.next().and_then(|d| d.parse::<u8>().ok()),
    ) {
        (Some(m @ 1..=12), Some(d)) => format!("{d} {}", MONTHS[m - 1]),
        _ => iso.to_string(),
    }
}

fn group_card(weeks: &[String], g: GroupCapability) -> GroupCard {
    let name = group_name_words(&g.group);
    // A trend needs two weeks, and an empty axis says nothing: both say so instead.
    let chart = if g.activities == 0 {
        format!(r#"<p class="muted chart-empty">No {name} exercises yet.</p>"#)
    } else if weeks.len() < 2 {
        r#"<p class="muted chart-empty">Not enough weeks yet for a trend: one week so far.</p>"#
            .to_string()
    } else {
        line_chart(&LineChart {
            title: &format!("{name} exercises per week"),
            x_label: "week starting",
            y_label: "exercises",
            series: vec![Series {
                label: String::new(),
                points: g
                    .weekly_count
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (i as f64, Some(*c as f64)))
                    .collect(),
            }],
            x_categories: Some(weeks.iter().map(|w| week_label(w)).collect()),
            y_axis: YAxis::Counts,
            frame: Frame::COMPACT,
        })
    };
    GroupCard {
        standing_pct: g.standing_share.map(|s| (s * 100.0).round() as i64),
        shift_pct: g.standing_shift.map(|s| (s * 100.0).round() as i64),
        mean_length: g.mean_duration_s.map(words::minutes),
        name: words::capitalised(&name),
        chart,
        g,
    }
}

/// The three quality plots, in minutes and plain axis names (the section says what they mean).
fn quality_charts(q: &QualityView, titles: &AdviceTitles) -> (String, String, String) {
    let mut tasks: Vec<String> = q.prediction.iter().map(|p| p.task.clone()).collect();
    tasks.sort();
    tasks.dedup();
    let prediction = line_chart(&LineChart {
        title: "Error of the predicted session length",
        x_label: "sessions learned from",
        y_label: "error (minutes)",
        series: tasks
            .iter()
            .map(|t| Series {
                label: titles.title(t),
                points: q
                    .prediction
                    .iter()
                    .filter(|p| &p.task == t)
                    .map(|p| (p.n as f64, Some((p.predicted_s - p.actual_s).abs() / 60.0)))
                    .collect(),
            })
            .collect(),
        x_categories: None,
        y_axis: YAxis::FromZero,
        frame: Frame::WIDE,
    });
    let theta = line_chart(&LineChart {
        title: "How far the preferences still moved",
        x_label: "round of learning",
        y_label: "distance to final",
        series: vec![Series {
            label: String::new(),
            points: q
                .theta_convergence
                .iter()
                .map(|(i, v)| (*i as f64, Some(v.max(0.0).sqrt())))
                .collect(),
        }],
        x_categories: None,
        y_axis: YAxis::FromZero,
        frame: Frame::WIDE,
    });
    let nll = line_chart(&LineChart {
        title: "Surprise per choice, per advice",
        x_label: "round of learning",
        y_label: "surprise per choice",
        series: q
            .nll_by_task
            .iter()
            .map(|(task, pts)| Series {
                label: titles.title(task),
                points: pts.iter().map(|(i, v)| (*i as f64, Some(*v))).collect(),
            })
            .collect(),
        x_categories: None,
        y_axis: YAxis::FromData,
        frame: Frame::WIDE,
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
    let drift = crate::service::drift::current(&mut conn, &guard).await?;
    // The model's diagnostics are for therapists; a caregiver's page does not read them.
    let therapist = user.user.role() == Role::Therapist;
    let quality = if therapist {
        Some(service::quality(&mut conn, &guard).await?)
    } else {
        None
    };
    let titles = AdviceTitles::new(catalogue::advice_sets(&mut conn).await?);
    drop(conn);
    let week_in_progress = capability
        .weeks
        .last()
        .filter(|w| {
            let today = time::OffsetDateTime::now_utc().date();
            time::Date::parse(w, time::macros::format_description!("[year]-[month]-[day]"))
                .is_ok_and(|monday| today < monday + time::Duration::days(7))
        })
        .map(|w| week_label(w));
    let groups = std::mem::take(&mut capability.groups)
        .into_iter()
        .map(|g| group_card(&capability.weeks, g))
        .collect();
    let (prediction_chart, theta_chart, nll_chart) = match &quality {
        Some(q) => quality_charts(q, &titles),
        None => Default::default(),
    };
    Ok(HtmlTemplate(ReportPage {
        title: format!("Report · {}", patient.display_name),
        nav: Nav::from(&user),
        prefs_chart: preference_chart(&prefs),
        motivation_chart: motivation_chart(&motivation),
        generated_at: Timestamp::now().local_minute(&patient.timezone),
        therapist,
        drift,
        week_in_progress,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weeks_are_labelled_by_day_and_month() {
        assert_eq!(week_label("2026-11-02"), "2 Nov");
        assert_eq!(week_label("2026-12-28"), "28 Dec");
    }
}
