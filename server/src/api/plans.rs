//! `GET /patients/{id}/plan`: what the patient's robots are served now, and which plan version
//! each robot last fetched (staff view).
use axum::Router;
use axum::extract::{Path, State};
use axum::routing::get;
use serde::Serialize;

use crate::auth::Staff;
use crate::auth::access::read_clinical;
use crate::db;
use crate::error::Result;
use crate::extract::ApiJson;
use crate::plan;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/patients/{patient_id}/plan", get(get_patient_plan))
}

/// A robot's view of the plan.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RobotPlanStatus {
    pub robot_id: String,
    pub name: String,
    /// The plan version the robot last fetched (`None`: never).
    pub fetched_version: Option<i64>,
    pub fetched_at: Option<String>,
    /// The plan version the agent reports running (heartbeat).
    pub running_version: Option<i64>,
    /// Whether the robot has the current plan.
    pub up_to_date: bool,
}

/// The plan and the robots' versions.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PatientPlan {
    #[schema(value_type = Object)]
    pub plan: protocol::Plan,
    pub etag: String,
    pub robots: Vec<RobotPlanStatus>,
}

#[utoipa::path(get, path = "/api/v1/patients/{patient_id}/plan", tag = "plan",
    responses((status = 200, body = PatientPlan), (status = 403), (status = 404)))]
pub async fn get_patient_plan(
    State(state): State<AppState>,
    Staff(user): Staff,
    Path(patient_id): Path<String>,
) -> Result<ApiJson<PatientPlan>> {
    let mut conn = state.db.acquire().await?;
    read_clinical(&mut conn, &user, &patient_id, "read", "plan", None).await?;
    let published = plan::current_plan(&mut conn, &patient_id).await?;
    let version = published.plan.plan_version;
    let robots = db::plans::robot_fetches(&mut conn, &patient_id)
        .await?
        .into_iter()
        .map(
            |(robot_id, name, fetched_version, fetched_at, running_version)| RobotPlanStatus {
                up_to_date: fetched_version == Some(version),
                robot_id,
                name,
                fetched_version,
                fetched_at,
                running_version,
            },
        )
        .collect();
    Ok(ApiJson(PatientPlan {
        plan: published.plan,
        etag: published.etag,
        robots,
    }))
}
