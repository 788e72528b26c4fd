//! `GET /robot/plan` (strong ETag, `If-None-Match` → 304) and `POST /robot/rank`.
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use protocol::{Plan, RankRequest, RankResponse};

use crate::auth::RobotAuth;
use crate::db;
use crate::db::audit::Actor;
use crate::error::{ApiError, Result};
use crate::extract::ApiJson;
use crate::plan;
use crate::state::AppState;

/// Whether an `If-None-Match` header names this ETag (or is `*`).
fn matches(headers: &HeaderMap, etag: &str) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .any(|t| t == etag || t == "*")
}

/// The robot's plan. Answers 304 with the same ETag when the robot already has it.
#[utoipa::path(get, path = "/api/v1/robot/plan", tag = "robot",
    responses((status = 200, description = "protocol::Plan, with a strong ETag"), (status = 304), (status = 401)))]
pub async fn get_plan(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    headers: HeaderMap,
) -> Result<Response> {
    let mut conn = state.db.acquire().await?;
    let published = plan::current_plan(&mut conn, &robot.patient_id).await?;
    db::plans::record_fetch(&mut conn, &robot, published.plan.plan_version).await?;
    let etag = HeaderValue::from_str(&published.etag).map_err(anyhow::Error::from)?;
    if matches(&headers, &published.etag) {
        return Ok((StatusCode::NOT_MODIFIED, [(header::ETAG, etag)]).into_response());
    }
    db::audit::record(
        &mut conn,
        Actor::Robot(&robot.id),
        "read",
        Some(&robot.patient_id),
        "plan",
        Some(&published.plan.plan_version.to_string()),
    )
    .await?;
    Ok((
        [
            (header::ETAG, etag),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        ApiJson::<Plan>(published.plan),
    )
        .into_response())
}

/// The ranking for a session state under the current plan's goal and model.
#[utoipa::path(post, path = "/api/v1/robot/rank", tag = "robot",
    responses((status = 200, description = "protocol::RankResponse"), (status = 409, description = "no active goal"), (status = 422)))]
pub async fn post_rank(
    State(state): State<AppState>,
    RobotAuth(robot): RobotAuth,
    ApiJson(req): ApiJson<RankRequest>,
) -> Result<ApiJson<RankResponse>> {
    for (i, a) in req.state.activities.iter().enumerate() {
        if !a.duration_s.is_finite() || a.duration_s < 0.0 || a.duration_s > 3600.0 {
            return Err(ApiError::invalid(
                format!("state.activities[{i}].duration_s"),
                "a duration is between 0 and 3600 seconds",
            ));
        }
    }
    let mut conn = state.db.acquire().await?;
    let published = plan::current_plan(&mut conn, &robot.patient_id).await?;
    let p = published.plan;
    let goal = p.goal.as_ref().ok_or_else(|| ApiError::Conflict {
        message: "the patient has no active goal today".into(),
        field: None,
    })?;
    let known = |id: &str| p.catalogue.iter().any(|c| c.id == id);
    if let Some(i) = req.state.activities.iter().position(|a| !known(&a.option)) {
        return Err(ApiError::invalid(
            format!("state.activities[{i}].option"),
            "unknown option",
        ));
    }
    let ranking = plan::rank::rank(
        &p.catalogue,
        &goal.target_groups,
        goal.session_length_s,
        p.model.as_ref().map(|m| m.theta.as_slice()),
        p.model.as_ref().map_or(1.0, |m| m.k),
        &req.state,
    )?;
    Ok(ApiJson(RankResponse {
        plan_version: p.plan_version,
        ranking,
    }))
}
