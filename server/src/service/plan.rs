//! The robot plan as its two readers get it: the robot polls its patient's plan and asks for
//! rankings; linked staff see the plan served now and which version each robot fetched. The
//! plan itself is computed and published by [`crate::plan`].
use protocol::{Plan, RankRequest, RankResponse};
use serde::Serialize;
use std::sync::Arc;

use axum::body::Bytes;

use sqlx::{AnyConnection, AnyPool};

use super::PatientGuard;
use crate::auth::access::PatientAction;
use crate::cache::Caches;
use crate::cache::plans::ServedPlan;
use crate::db;
use crate::db::robots::Robot;
use crate::domain::{Action, Entity, RobotId, Timestamp};
use crate::error::{ApiError, Result};
use crate::export::btcpp;
use crate::plan;

/// A robot's view of the plan.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RobotPlanStatus {
    pub robot_id: RobotId,
    pub name: String,
    /// The plan version the robot last fetched (`None`: never).
    pub fetched_version: Option<i64>,
    pub fetched_at: Option<Timestamp>,
    /// The plan version the agent reports running (heartbeat).
    pub running_version: Option<i64>,
    /// Whether the robot has the current plan.
    pub up_to_date: bool,
}

/// The plan and the robots' versions.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PatientPlan {
    #[schema(value_type = Object)]
    pub plan: Plan,
    pub etag: String,
    pub robots: Vec<RobotPlanStatus>,
}

/// The plan served now and the version each of the patient's robots fetched (linked staff).
pub async fn for_staff(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<PatientPlan> {
    guard
        .read(
            conn,
            PatientAction::ReadDiagnostics,
            Action::Read,
            Entity::Plan,
            None,
        )
        .await?;
    let published = plan::current_plan(conn, guard.patient_id()).await?;
    let version = published.plan.plan_version;
    let robots = db::plans::robot_fetches(conn, guard.patient_id())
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
    Ok(PatientPlan {
        plan: published.plan,
        etag: published.etag,
        robots,
    })
}

/// A robot's poll of its plan as JSON, the hot path: the plan as served (from the plan cache
/// while nothing it is computed from changed) and whether to send it (false: the robot's
/// `If-None-Match` named its ETag). Records the version fetched and audits a sent plan (see
/// [`delivered`]). A poll that changes nothing takes no database connection.
pub async fn poll(
    pool: &AnyPool,
    caches: &Caches,
    robot: &Robot,
    has: impl Fn(&str) -> bool,
) -> Result<(Arc<ServedPlan>, bool)> {
    let guard = PatientGuard::robot(robot);
    guard.allow(PatientAction::RunSessions)?;
    let served = caches.plans.served(pool, guard.patient_id()).await?;
    let send = !has(&served.etag);
    delivered(pool, caches, &guard, robot, served.version, send).await?;
    Ok((served, send))
}

/// What a robot's poll of the XML tree gets.
pub enum TreePoll {
    /// The robot already has this version (its `If-None-Match` named the tree's ETag).
    NotModified { etag: String },
    /// The tree of the plan's graph.
    Tree { etag: String, xml: Bytes },
}

/// A robot's poll of its plan as a BehaviorTree.CPP tree: the same cached plan as [`poll`],
/// under the tree's own ETag (`has` is asked about that one). 409 without an active goal; a
/// tree not sent (409) is not recorded as delivered.
pub async fn poll_tree(
    pool: &AnyPool,
    caches: &Caches,
    robot: &Robot,
    has: impl Fn(&str) -> bool,
) -> Result<TreePoll> {
    let guard = PatientGuard::robot(robot);
    guard.allow(PatientAction::RunSessions)?;
    let served = caches.plans.served(pool, guard.patient_id()).await?;
    let etag = btcpp::etag(&served.etag);
    let answer = if has(&etag) {
        TreePoll::NotModified { etag }
    } else {
        TreePoll::Tree {
            xml: served.tree()?,
            etag,
        }
    };
    let send = matches!(answer, TreePoll::Tree { .. });
    delivered(pool, caches, &guard, robot, served.version, send).await?;
    Ok(answer)
}

/// What a poll writes: the version the robot fetched, when it changed or the record is older
/// than `db::robots::SEEN_REFRESH` (noted in the robot cache, so the next poll sees it), and
/// then, if the plan is sent, its audit row. So every version a robot receives is audited, and
/// again at most every `SEEN_REFRESH` while it keeps downloading the same one: the same robot
/// reading the same plan again within seconds is the same read, and an audit row (a write) per
/// download made the 200 poll a queue on SQLite's write lock (issue 14).
async fn delivered(
    pool: &AnyPool,
    caches: &Caches,
    guard: &PatientGuard,
    robot: &Robot,
    version: i64,
    send: bool,
) -> Result<()> {
    let now = time::OffsetDateTime::now_utc();
    if !db::plans::fetch_unrecorded(robot, version, now) {
        return Ok(());
    }
    let mut conn = pool.acquire().await?;
    let at = db::plans::record_fetch(&mut conn, robot.id, version, now).await?;
    let mut fetched = robot.clone();
    fetched.plan_fetched_version = Some(version);
    fetched.plan_fetched_at = Some(at);
    caches.robots.noted(&fetched);
    if send {
        guard
            .audit(
                &mut conn,
                Action::Read,
                Entity::Plan,
                Some(version.to_string()),
            )
            .await?;
    }
    Ok(())
}

/// The ranking for a session state under the current plan's goal and model.
pub async fn rank(
    conn: &mut AnyConnection,
    robot: &Robot,
    req: &RankRequest,
) -> Result<RankResponse> {
    let guard = PatientGuard::robot(robot);
    guard.allow(PatientAction::RunSessions)?;
    // The engine's limit on a session's activities, as for uploads.
    let most = orirl::trajectory::MAX_ACTIVITIES;
    if req.state.activities.len() > most {
        return Err(ApiError::invalid(
            "state.activities",
            format!("a session holds at most {most} activities"),
        ));
    }
    for (i, a) in req.state.activities.iter().enumerate() {
        if !a.duration_s.is_finite() || a.duration_s < 0.0 || a.duration_s > 3600.0 {
            return Err(ApiError::invalid(
                format!("state.activities[{i}].duration_s"),
                "a duration is between 0 and 3600 seconds",
            ));
        }
    }
    let p = plan::current_plan(conn, guard.patient_id()).await?.plan;
    let goal = p.goal.as_ref().ok_or_else(|| ApiError::Conflict {
        message: "the patient has no active goal today".into(),
        field: None,
    })?;
    // The state may hold an option retired since the robot's plan: known, just not offered.
    let entries = db::catalogue::list_options(conn, crate::inference::engine::CATALOGUE).await?;
    let known = |id: &str| entries.iter().any(|c| c.id == id);
    if let Some(i) = req.state.activities.iter().position(|a| !known(&a.option)) {
        return Err(ApiError::invalid(
            format!("state.activities[{i}].option"),
            "unknown option",
        ));
    }
    let ranking = plan::rank::rank(&entries, &p.catalogue, goal, p.model.as_ref(), &req.state)?;
    Ok(RankResponse {
        plan_version: p.plan_version,
        ranking,
    })
}

/// The newest published plan version of the guarded patient (robot badges compare the
/// version each robot fetched with it); reads no clinical data.
pub async fn latest_version(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Option<i64>> {
    guard.allow(PatientAction::ReadRobots)?;
    Ok(db::plans::latest(conn, guard.patient_id())
        .await?
        .map(|(v, _)| v))
}
