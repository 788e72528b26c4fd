//! Robot authentication from memory: token hash → the robot's record, as read from the
//! database when the token was first presented. An entry is served only while no revocation
//! happened since it was read ([`super::generation::access`]): a revocation commits, then moves
//! the counter, so the revoked token's very next request reads the database again and gets
//! 401. What requests write about a robot (last seen, the plan version fetched, a heartbeat)
//! is written to the database as before and noted here, so the record served stays the stored
//! one and the write throttles keep working.
use std::collections::HashMap;
use std::sync::RwLock;

use sqlx::AnyPool;

use super::generation::{self, ChangeFeed};
use crate::db;
use crate::db::robots::Robot;
use crate::domain::RobotId;

struct Entry {
    robot: Robot,
    /// The revocation counter when it was read.
    access: u64,
}

#[derive(Default)]
struct Entries {
    by_hash: HashMap<String, Entry>,
    hash_of: HashMap<RobotId, String>,
}

/// The authenticated robots, by token hash.
pub struct RobotCache {
    enabled: bool,
    changes: std::sync::Arc<ChangeFeed>,
    entries: RwLock<Entries>,
}

impl RobotCache {
    /// A cache checked against the database's changes (`changes`); a disabled one reads the database on every request.
    pub fn new(enabled: bool, changes: std::sync::Arc<ChangeFeed>) -> Self {
        RobotCache {
            enabled,
            changes,
            entries: RwLock::default(),
        }
    }

    /// The live robot holding the token with this hash, its `last_seen_at` refreshed when
    /// stale (as `db::robots::authenticate`); a connection is taken only for a miss or a write.
    pub async fn authenticate(
        &self,
        pool: &AnyPool,
        token_hash: &str,
    ) -> sqlx::Result<Option<Robot>> {
        // Read before the database: a revocation committed meanwhile makes this entry stale.
        if self.enabled {
            self.changes.sync(pool).await?;
        }
        let access = generation::access();
        if let Some(mut robot) = self.lookup(token_hash, access) {
            let now = time::OffsetDateTime::now_utc();
            if db::robots::seen_is_stale(robot.last_seen_at, now) {
                let mut conn = pool.acquire().await?;
                robot.last_seen_at = Some(db::robots::mark_seen(&mut conn, robot.id, now).await?);
                self.noted(&robot);
            }
            return Ok(Some(robot));
        }
        let mut conn = pool.acquire().await?;
        let found = db::robots::authenticate(&mut conn, token_hash).await?;
        if let Some(robot) = &found
            && self.enabled
        {
            let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
            entries.hash_of.insert(robot.id, token_hash.to_string());
            entries.by_hash.insert(
                token_hash.to_string(),
                Entry {
                    robot: robot.clone(),
                    access,
                },
            );
        }
        Ok(found)
    }

    fn lookup(&self, token_hash: &str, access: u64) -> Option<Robot> {
        if !self.enabled {
            return None;
        }
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        let entry = entries.by_hash.get(token_hash)?;
        (entry.access == access).then(|| entry.robot.clone())
    }

    /// The robot's record as just written (a heartbeat, a plan fetch, last seen).
    pub fn noted(&self, robot: &Robot) {
        if !self.enabled {
            return;
        }
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        let Entries { by_hash, hash_of } = &mut *entries;
        if let Some(entry) = hash_of.get(&robot.id).and_then(|h| by_hash.get_mut(h)) {
            entry.robot = robot.clone();
        }
    }
}
