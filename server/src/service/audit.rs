//! Writing and reading the audit log. Rows come only from here (and, for reads and changes of
//! one patient's data, from [`super::guard::PatientGuard::audit`]), built from typed actors and
//! the [`Action`]/[`Entity`] enums, so no caller can misname one.
use sqlx::SqliteConnection;

use crate::auth::access::require_role;
use crate::db;
pub use crate::db::audit::AuditEntry;
use crate::db::users::User;
use crate::domain::{Action, ActorKind, Entity, PatientId, RobotId, Role, UserId};
use crate::error::Result;

/// Who acted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Actor {
    User(UserId),
    Robot(RobotId),
    System,
}

impl Actor {
    fn stored(self) -> (ActorKind, Option<String>) {
        match self {
            Actor::User(id) => (ActorKind::User, Some(id.to_string())),
            Actor::Robot(id) => (ActorKind::Robot, Some(id.to_string())),
            Actor::System => (ActorKind::System, None),
        }
    }
}

/// Records that `actor` did `action` to `entity` (of `patient`, when it is one patient's data).
pub async fn record(
    conn: &mut SqliteConnection,
    actor: Actor,
    action: Action,
    patient: Option<PatientId>,
    entity: Entity,
    entity_id: Option<String>,
) -> Result<()> {
    db::audit::insert(conn, actor.stored(), action, patient, entity, entity_id).await?;
    Ok(())
}

/// The latest entries, newest first (admins only; `limit` is clamped to 1–5000).
pub async fn list(
    conn: &mut SqliteConnection,
    caller: &User,
    patient: Option<PatientId>,
    limit: Option<i64>,
) -> Result<Vec<AuditEntry>> {
    require_role(caller, Role::Admin)?;
    let limit = limit.unwrap_or(200).clamp(1, 5000);
    Ok(db::audit::list(conn, patient, limit).await?)
}
