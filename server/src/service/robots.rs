//! Robots: admins register them to a patient (the token is shown once) and revoke them; the
//! patient's linked staff see them and when they were last seen; a robot reports a heartbeat.
use std::collections::HashMap;

use serde::Serialize;
use sqlx::{AnyConnection, AnyPool};

use super::PatientGuard;
use crate::auth::access::{PatientAction, require_role};
use crate::auth::token;
use crate::cache::{Caches, generation};
use crate::db;
use crate::db::patients::Patient;
use crate::db::robots::Robot;
use crate::db::users::User;
use crate::domain::{Action, Entity, PatientId, RobotId, Role, text};
use crate::error::{ApiError, Result};

/// The new robot and its token (shown this once).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RegisteredRobot {
    pub robot: Robot,
    pub token: String,
}

/// The patient's robots.
pub async fn list(conn: &mut AnyConnection, guard: &PatientGuard) -> Result<Vec<Robot>> {
    guard
        .read(
            conn,
            PatientAction::ReadRobots,
            Action::List,
            Entity::Robot,
            None,
        )
        .await?;
    Ok(db::robots::list_for_patient(conn, guard.patient_id()).await?)
}

/// Every robot of the clinic (admins).
pub async fn list_all(conn: &mut AnyConnection, caller: &User) -> Result<Vec<Robot>> {
    require_role(caller, Role::Admin)?;
    Ok(db::robots::list_all(conn).await?)
}

/// A robot of the clinic with its patient and the patient's newest plan version.
#[derive(Debug, Clone)]
pub struct ClinicRobot {
    pub robot: Robot,
    pub patient: Patient,
    pub latest_plan: Option<i64>,
}

/// Every robot of the clinic with its patient (archived ones too) and the newest plan version
/// it should run (admins).
pub async fn clinic(conn: &mut AnyConnection, caller: &User) -> Result<Vec<ClinicRobot>> {
    let robots = list_all(conn, caller).await?;
    let patients: HashMap<PatientId, Patient> = db::patients::list_all(conn, true)
        .await?
        .into_iter()
        .map(|p| (p.id, p))
        .collect();
    let plans: HashMap<PatientId, i64> = db::plans::latest_versions(conn)
        .await?
        .into_iter()
        .collect();
    Ok(robots
        .into_iter()
        .filter_map(|robot| {
            Some(ClinicRobot {
                patient: patients.get(&robot.patient_id)?.clone(),
                latest_plan: plans.get(&robot.patient_id).copied(),
                robot,
            })
        })
        .collect())
}

/// Registers a robot to a patient inside the caller's transaction (no access check: the
/// admin API and the demo seed decide that); returns the robot and its token.
pub async fn insert(
    conn: &mut AnyConnection,
    patient: PatientId,
    name: &str,
) -> Result<RegisteredRobot> {
    let name = name.trim();
    text::no_nul(name).map_err(|m| ApiError::invalid("name", m))?;
    if name.is_empty() || name.len() > 100 {
        return Err(ApiError::invalid(
            "name",
            "robot name must be 1-100 characters",
        ));
    }
    let secret = token::generate(token::ROBOT_PREFIX);
    let robot = db::robots::insert(conn, patient, name, &token::hash(&secret)).await?;
    Ok(RegisteredRobot {
        robot,
        token: secret,
    })
}

/// Registers a robot to a live patient (admins).
pub async fn register(
    pool: &AnyPool,
    caller: &User,
    patient: PatientId,
    name: &str,
) -> Result<RegisteredRobot> {
    let (mut tx, guard) =
        PatientGuard::write(pool, caller, patient, PatientAction::ManageRobots).await?;
    if guard.patient()?.archived_at.is_some() {
        return Err(ApiError::Conflict {
            message: "the patient is archived".into(),
            field: None,
        });
    }
    let registered = insert(&mut tx, patient, name).await?;
    guard
        .audit(
            &mut tx,
            Action::Register,
            Entity::Robot,
            Some(registered.robot.id.to_string()),
        )
        .await?;
    tx.commit().await?;
    Ok(registered)
}

/// A robot and the guard of its patient, for `action` (404 when unknown or not visible).
async fn robot_for(
    conn: &mut AnyConnection,
    caller: &User,
    id: RobotId,
    action: PatientAction,
) -> Result<(Robot, PatientGuard)> {
    let robot = db::robots::get(conn, id).await?.ok_or(ApiError::NotFound)?;
    let guard = PatientGuard::staff(conn, caller, robot.patient_id).await?;
    guard.allow(action)?;
    Ok((robot, guard))
}

/// One robot. A robot record says when someone at the patient's home last used it: audited
/// like the patient's robot list.
pub async fn get(conn: &mut AnyConnection, caller: &User, id: RobotId) -> Result<Robot> {
    let (robot, guard) = robot_for(conn, caller, id, PatientAction::ReadRobots).await?;
    guard
        .audit(conn, Action::Read, Entity::Robot, Some(id.to_string()))
        .await?;
    Ok(robot)
}

/// Revokes a robot's token; it stops working at once, also where it is remembered (admins).
pub async fn revoke(pool: &AnyPool, caller: &User, id: RobotId) -> Result<Robot> {
    let mut tx = db::begin_write(pool).await?;
    let (_, guard) = robot_for(&mut tx, caller, id, PatientAction::ManageRobots).await?;
    db::robots::revoke(&mut tx, id).await?;
    guard
        .audit(&mut tx, Action::Revoke, Entity::Robot, Some(id.to_string()))
        .await?;
    let robot = db::robots::get(&mut tx, id)
        .await?
        .ok_or(ApiError::NotFound)?;
    generation::commit_access(tx).await?;
    Ok(robot)
}

/// Records a robot's heartbeat and returns its refreshed record (also what its token's next
/// request is authenticated as).
pub async fn heartbeat(
    conn: &mut AnyConnection,
    caches: &Caches,
    robot: &Robot,
    beat: &protocol::Heartbeat,
) -> Result<Robot> {
    text::no_nul(&beat.agent_version).map_err(|m| ApiError::invalid("agent_version", m))?;
    if beat.agent_version.trim().is_empty() || beat.agent_version.len() > 100 {
        return Err(ApiError::invalid(
            "agent_version",
            "agent version must be 1-100 characters",
        ));
    }
    if beat.plan_version.is_some_and(|v| v < 0) {
        return Err(ApiError::invalid(
            "plan_version",
            "plan version is negative",
        ));
    }
    db::robots::record_heartbeat(conn, robot.id, beat).await?;
    let robot = db::robots::get(conn, robot.id)
        .await?
        .ok_or(ApiError::Unauthorized)?;
    caches.robots.noted(&robot);
    Ok(robot)
}
