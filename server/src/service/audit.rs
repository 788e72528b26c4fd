//! Writing and reading the audit log. Rows come only from here (and, for reads and changes of
//! one patient's data, from [`super::guard::PatientGuard::audit`]), built from typed actors and
//! the [`Action`]/[`Entity`] enums, so no caller can misname one.
use sqlx::AnyConnection;

use crate::auth::access::require_role;
use crate::db;
pub use crate::db::audit::{AuditEntry, AuditFilter};
use crate::db::users::User;
use crate::domain::{Action, ActorKind, Entity, PatientId, RobotId, Role, Timestamp, UserId};
use crate::error::{ApiError, Result};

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
    conn: &mut AnyConnection,
    actor: Actor,
    action: Action,
    patient: Option<PatientId>,
    entity: Entity,
    entity_id: Option<String>,
) -> Result<()> {
    db::audit::insert(conn, actor.stored(), action, patient, entity, entity_id).await?;
    Ok(())
}

/// An audit search as a query string or filter form sends it: text, empty meaning "any".
#[derive(Debug, Clone, Default, serde::Deserialize, utoipa::IntoParams)]
pub struct AuditSearch {
    /// Only entries about this patient.
    #[serde(default)]
    pub patient_id: Option<String>,
    /// Only entries by this user or robot (its id).
    #[serde(default)]
    pub actor_id: Option<String>,
    /// Only this action (`read`, `update`, `export`, …).
    #[serde(default)]
    pub action: Option<String>,
    /// From this day on (`YYYY-MM-DD`, UTC).
    #[serde(default)]
    pub from: Option<String>,
    /// Up to and including this day (`YYYY-MM-DD`, UTC).
    #[serde(default)]
    pub to: Option<String>,
}

fn given(v: &Option<String>) -> Option<&str> {
    v.as_deref().map(str::trim).filter(|s| !s.is_empty())
}

fn day(field: &str, v: &Option<String>) -> Result<Option<time::Date>> {
    let fmt = time::macros::format_description!("[year]-[month]-[day]");
    given(v)
        .map(|s| {
            time::Date::parse(s, fmt)
                .map_err(|_| ApiError::invalid(field, "a day is written YYYY-MM-DD"))
        })
        .transpose()
}

impl AuditSearch {
    /// The filter it asks for; 422 naming the field that does not parse.
    pub fn filter(&self) -> Result<AuditFilter> {
        let patient_id = given(&self.patient_id)
            .map(|s| {
                s.parse::<PatientId>()
                    .map_err(|_| ApiError::invalid("patient_id", "not a patient id"))
            })
            .transpose()?;
        let action = given(&self.action)
            .map(|s| {
                serde_json::from_value::<Action>(serde_json::Value::String(s.into()))
                    .map_err(|_| ApiError::invalid("action", format!("no action is called `{s}`")))
            })
            .transpose()?;
        let from = day("from", &self.from)?;
        let to = day("to", &self.to)?;
        if let (Some(f), Some(t)) = (from, to)
            && t < f
        {
            return Err(ApiError::invalid("to", "the range ends before it starts"));
        }
        let midnight = |d: time::Date| Timestamp(d.midnight().assume_utc());
        Ok(AuditFilter {
            patient_id,
            actor_id: given(&self.actor_id).map(str::to_string),
            action,
            from: from.map(midnight),
            until: to.and_then(|d| d.next_day()).map(midnight),
        })
    }
}

/// Entries matching `search`, newest first (admins only, checked before the search is parsed;
/// `limit` is clamped to 1–5000).
pub async fn list(
    conn: &mut AnyConnection,
    caller: &User,
    search: &AuditSearch,
    limit: Option<i64>,
    offset: Option<i64>,
) -> Result<Vec<AuditEntry>> {
    require_role(caller, Role::Admin)?;
    let filter = search.filter()?;
    let limit = limit.unwrap_or(200).clamp(1, 5000);
    let offset = offset.unwrap_or(0).max(0);
    Ok(db::audit::search(conn, &filter, limit, offset).await?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn search(from: &str, to: &str) -> AuditSearch {
        AuditSearch {
            from: Some(from.into()),
            to: Some(to.into()),
            action: Some(" ".into()),
            ..AuditSearch::default()
        }
    }

    #[test]
    fn a_day_range_is_half_open_and_includes_the_last_day() {
        let f = search("2026-03-01", "2026-03-02").filter().unwrap();
        assert_eq!(
            f.from.unwrap().to_string(),
            "2026-03-01T00:00:00.000000000Z"
        );
        assert_eq!(
            f.until.unwrap().to_string(),
            "2026-03-03T00:00:00.000000000Z"
        );
        assert_eq!(f.action, None, "a blank field filters nothing");
    }

    #[test]
    fn filters_that_do_not_parse_name_their_field() {
        let field = |s: AuditSearch| s.filter().unwrap_err().body().field;
        assert_eq!(field(search("2026-3-1", "")).as_deref(), Some("from"));
        assert_eq!(
            field(search("2026-03-02", "2026-03-01")).as_deref(),
            Some("to")
        );
        let bad_action = AuditSearch {
            action: Some("delete".into()),
            ..AuditSearch::default()
        };
        assert_eq!(field(bad_action).as_deref(), Some("action"));
        let bad_patient = AuditSearch {
            patient_id: Some("p-1".into()),
            ..AuditSearch::default()
        };
        assert_eq!(field(bad_patient).as_deref(), Some("patient_id"));
    }
}
