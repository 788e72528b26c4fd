//! `/patients/{id}/plan`: what the robots run now — today's goal, the compiled execution graph
//! drawn as a diagram, the top of the option ranking and which plan version each robot has.
//! The same service call as `GET /api/v1/patients/{id}/plan`; `/patients/{id}/plan/behavior-tree.xml`
//! downloads the graph as a BehaviorTree.CPP v4 tree (what `GET /api/v1/robot/plan` answers a
//! robot asking for `application/xml`).
use askama::Template;
use axum::Router;
use axum::extract::State;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use super::layout::{Nav, PagePath, open};
use super::words::{self, AdviceTitles};
use super::{HtmlTemplate, PageError};
use crate::auth::web::PageUser;
use crate::charts::graph::{graph_diagram, guard_words, node_title};
use crate::db::patients::Patient;
use crate::domain::PatientId;
use crate::export::btcpp;
use crate::service::plan::{self as service, PatientPlan};
use crate::service::{catalogue, patients};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{patient_id}/plan", get(show_plan))
        .route(
            "/patients/{patient_id}/plan/behavior-tree.xml",
            get(download_behavior_tree),
        )
}

/// An edge in words, for the table beside the diagram (screen readers, print).
pub struct EdgeRow {
    pub from: String,
    pub to: String,
    pub guard: String,
}

/// One of the options offered first: its title (an added option's, too) and id.
pub struct RankRow {
    pub title: String,
    pub option: String,
    pub score: f64,
    pub reasons: String,
}

/// A node in words.
pub struct NodeRow {
    pub id: String,
    pub title: &'static str,
}

#[derive(Template)]
#[template(path = "plan.html")]
struct PlanPage {
    title: String,
    nav: Nav,
    patient: Patient,
    plan: PatientPlan,
    diagram: String,
    nodes: Vec<NodeRow>,
    edges: Vec<EdgeRow>,
    top: Vec<RankRow>,
    /// Today's advice set by its title ("Pelvic tilt"), not its key.
    advice_title: String,
}

impl PlanPage {
    fn mins(&self, seconds: &f64) -> String {
        words::minutes(*seconds)
    }
}

async fn show_plan(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<HtmlTemplate<PlanPage>, PageError> {
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let patient = patients::get(&mut conn, &guard).await?;
    let plan = service::for_staff(&mut conn, &guard).await?;
    let advice_title = match &plan.plan.goal {
        Some(g) => AdviceTitles::new(catalogue::advice_sets(&mut conn).await?).title(&g.advice_set),
        None => String::new(),
    };
    let (diagram, nodes, edges) = match &plan.plan.graph {
        Some(g) => (
            graph_diagram(g),
            g.nodes
                .iter()
                .map(|n| NodeRow {
                    id: n.id.clone(),
                    title: node_title(&n.kind),
                })
                .collect(),
            g.edges
                .iter()
                .map(|e| EdgeRow {
                    from: e.from.clone(),
                    to: e.to.clone(),
                    guard: guard_words(&e.guard),
                })
                .collect(),
        ),
        None => (String::new(), vec![], vec![]),
    };
    let top = plan
        .plan
        .ranking
        .iter()
        .take(6)
        .map(|r| RankRow {
            title: plan
                .plan
                .catalogue
                .iter()
                .find(|o| o.id == r.option)
                .map_or_else(|| r.option.clone(), |o| o.title.clone()),
            option: r.option.clone(),
            score: r.score,
            reasons: r.reasons.join("; "),
        })
        .collect();
    Ok(HtmlTemplate(PlanPage {
        title: format!("Plan · {}", patient.display_name),
        nav: Nav::from(&user),
        patient,
        plan,
        diagram,
        nodes,
        edges,
        top,
        advice_title,
    }))
}

/// The graph served now as a BehaviorTree.CPP v4 XML file (an attachment named by patient and
/// plan version), read through the same audited service call as the page.
async fn download_behavior_tree(
    State(state): State<AppState>,
    user: PageUser,
    PagePath(patient_id): PagePath<PatientId>,
) -> Result<Response, PageError> {
    let (mut conn, guard) = open(&state, &user, patient_id).await?;
    let plan = service::for_staff(&mut conn, &guard).await?;
    let xml = btcpp::graph_tree(plan.plan.graph.as_ref())?;
    let file = format!(
        "attachment; filename=\"robota-plan-{}-v{}.xml\"",
        patient_id, plan.plan.plan_version
    );
    Ok((
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(btcpp::MEDIA_TYPE),
            ),
            (
                header::CONTENT_DISPOSITION,
                HeaderValue::from_str(&file).map_err(anyhow::Error::from)?,
            ),
        ],
        xml,
    )
        .into_response())
}
