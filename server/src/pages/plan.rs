//! `/patients/{id}/plan`: what the robots run now — today's goal, the compiled execution graph
//! drawn as a diagram, the top of the option ranking and which plan version each robot has.
//! Data from `GET /api/v1/patients/{id}/plan`'s handler.
use askama::Template;
use axum::Router;
use axum::extract::{Path, State};
use axum::routing::get;

use super::patients::Nav;
use super::via_api::{args, body};
use super::{HtmlTemplate, PageError};
use crate::api::patients as api_patients;
use crate::api::plans::{self as api, PatientPlan};
use crate::auth::web::PageUser;
use crate::charts::graph::{graph_diagram, guard_words, node_title};
use crate::db::patients::Patient;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/patients/{patient_id}/plan", get(show_plan))
}

/// An edge in words, for the table beside the diagram (screen readers, print).
pub struct EdgeRow {
    pub from: String,
    pub to: String,
    pub guard: String,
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
}

async fn show_plan(
    State(state): State<AppState>,
    user: PageUser,
    Path(patient_id): Path<String>,
) -> Result<HtmlTemplate<PlanPage>, PageError> {
    let (s, staff, p) = args(&state, &user, patient_id.clone());
    let patient = body(api_patients::get_patient(s, staff, p).await)?;
    let (s, staff, p) = args(&state, &user, patient_id);
    let plan = body(api::get_patient_plan(s, staff, p).await)?;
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
    Ok(HtmlTemplate(PlanPage {
        title: format!("Plan · {}", patient.display_name),
        nav: Nav::from(&user),
        patient,
        plan,
        diagram,
        nodes,
        edges,
    }))
}
