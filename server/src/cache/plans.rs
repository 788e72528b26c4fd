//! The plan of each patient as a robot receives it: the JSON bytes, the ETag and the version,
//! kept until what the plan is computed from changes ([`super::generation`]) or the patient's
//! local day ends (the plan shows today's goal and today's sessions). A poll that finds its
//! patient's entry answers from memory; any other computes the plan exactly as before
//! (`plan::current_plan`, which also publishes a new version when the content changed) and
//! keeps the result. The XML representation (a BehaviorTree.CPP tree of the plan's graph) is
//! drawn from the same entry, once, when a robot first asks for it.
use std::collections::HashMap;
use std::sync::{Arc, OnceLock, RwLock};

use axum::body::Bytes;
use axum::http::HeaderValue;
use sqlx::AnyPool;
use time::OffsetDateTime;

use protocol::ExecutionGraph;

use super::generation::{self, ChangeFeed, PlanGeneration};
use crate::domain::PatientId;
use crate::export::btcpp;
use crate::plan::{self, PublishedPlan};

/// A plan as served: the body of a 200, its ETag, and what it was computed at.
#[derive(Debug)]
pub struct ServedPlan {
    pub version: i64,
    pub etag: String,
    pub etag_header: HeaderValue,
    /// The JSON body, exactly as `axum::Json` writes the plan.
    pub body: Bytes,
    /// The XML tree, drawn when first asked for (most robots poll JSON only, and the cache
    /// keeps no more than their bytes for them).
    tree: OnceLock<Bytes>,
    generation: PlanGeneration,
    /// The patient's local day it was computed in, `[start, end)` in Unix seconds.
    day: (i64, i64),
}

impl ServedPlan {
    fn new(published: PublishedPlan, generation: PlanGeneration) -> anyhow::Result<Self> {
        Ok(ServedPlan {
            version: published.plan.plan_version,
            etag_header: HeaderValue::from_str(&published.etag)?,
            body: Bytes::from(serde_json::to_vec(&published.plan)?),
            etag: published.etag,
            tree: OnceLock::new(),
            generation,
            day: (
                published.day.start.unix_timestamp(),
                published.day.end.unix_timestamp(),
            ),
        })
    }

    /// The plan's graph as a BehaviorTree.CPP v4 tree, drawn once; 409 without an active goal.
    /// The graph is read back from the JSON body (numbers round-trip exactly), so that an entry
    /// holds one copy of the plan.
    pub fn tree(&self) -> crate::error::Result<Bytes> {
        #[derive(serde::Deserialize)]
        struct Graph {
            graph: Option<ExecutionGraph>,
        }
        if let Some(xml) = self.tree.get() {
            return Ok(xml.clone());
        }
        let plan: Graph = serde_json::from_slice(&self.body).map_err(anyhow::Error::from)?;
        let xml = Bytes::from(btcpp::graph_tree(plan.graph.as_ref())?);
        // Two polls drawing at once draw the same tree; either one is kept.
        Ok(self.tree.get_or_init(|| xml).clone())
    }

    /// Whether this is still the plan at `generation` and `now`.
    fn holds(&self, generation: PlanGeneration, now: OffsetDateTime) -> bool {
        let t = now.unix_timestamp();
        self.generation == generation && self.day.0 <= t && t < self.day.1
    }
}

/// The served plans of the patients whose robots poll, at most `capacity` of them.
pub struct PlanCache {
    enabled: bool,
    changes: std::sync::Arc<ChangeFeed>,
    capacity: usize,
    entries: RwLock<HashMap<PatientId, Arc<ServedPlan>>>,
}

impl PlanCache {
    /// A cache of up to `capacity` patients' plans, checked against the database's changes (`changes`); a disabled
    /// one computes every poll.
    pub fn new(enabled: bool, capacity: usize, changes: std::sync::Arc<ChangeFeed>) -> Self {
        PlanCache {
            enabled: enabled && capacity > 0,
            changes,
            capacity,
            entries: RwLock::default(),
        }
    }

    /// The patient's plan as served now: from memory while it holds, else computed (and
    /// published, when its content changed) and kept. Only a miss takes a connection.
    pub async fn served(
        &self,
        pool: &AnyPool,
        patient: PatientId,
    ) -> anyhow::Result<Arc<ServedPlan>> {
        let now = OffsetDateTime::now_utc();
        // Read before computing: a change committed meanwhile leaves this entry stale. (A
        // disabled cache keeps nothing, so it needs no sync.)
        if self.enabled {
            self.changes.sync(pool).await?;
        }
        let generation = generation::plan(patient);
        if let Some(hit) = self.lookup(patient, generation, now) {
            return Ok(hit);
        }
        let mut conn = pool.acquire().await?;
        let published = plan::current_plan_at(&mut conn, patient, now).await?;
        let served = Arc::new(ServedPlan::new(published, generation)?);
        if self.enabled {
            self.keep(patient, served.clone());
        }
        Ok(served)
    }

    fn lookup(
        &self,
        patient: PatientId,
        generation: PlanGeneration,
        now: OffsetDateTime,
    ) -> Option<Arc<ServedPlan>> {
        if !self.enabled {
            return None;
        }
        let entries = self.entries.read().unwrap_or_else(|e| e.into_inner());
        entries
            .get(&patient)
            .filter(|p| p.holds(generation, now))
            .cloned()
    }

    fn keep(&self, patient: PatientId, served: Arc<ServedPlan>) {
        let mut entries = self.entries.write().unwrap_or_else(|e| e.into_inner());
        if entries.len() >= self.capacity && !entries.contains_key(&patient) {
            // Full: make room by dropping any one plan (it is recomputed when next polled).
            if let Some(other) = entries.keys().next().copied() {
                entries.remove(&other);
            }
        }
        entries.insert(patient, served);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use time::macros::datetime;

    fn served(generation: PlanGeneration, day: (OffsetDateTime, OffsetDateTime)) -> ServedPlan {
        ServedPlan {
            version: 1,
            etag: "\"p1\"".into(),
            etag_header: HeaderValue::from_static("\"p1\""),
            body: Bytes::from_static(b"{}"),
            tree: OnceLock::new(),
            generation,
            day: (day.0.unix_timestamp(), day.1.unix_timestamp()),
        }
    }

    #[test]
    fn a_plan_holds_for_its_generation_within_the_patients_day() {
        let patient = PatientId::new();
        let now = generation::plan(patient);
        // Amsterdam's 14 December (UTC+1): from 23:00 UTC on the 13th to 23:00 UTC on the 14th.
        let day = (
            datetime!(2026-12-13 23:00 UTC),
            datetime!(2026-12-14 23:00 UTC),
        );
        let plan = served(now, day);
        assert!(plan.holds(now, datetime!(2026-12-13 23:00 UTC)));
        assert!(plan.holds(now, datetime!(2026-12-14 22:59:59 UTC)));
        // The day rolled over (or the clock went back): computed again.
        assert!(!plan.holds(now, datetime!(2026-12-14 23:00 UTC)));
        assert!(!plan.holds(now, datetime!(2026-12-13 22:59:59 UTC)));
        generation::patient_changed(patient);
        assert!(!plan.holds(generation::plan(patient), datetime!(2026-12-14 12:00 UTC)));
    }

    #[test]
    fn a_full_cache_keeps_the_new_plan() {
        let cache = PlanCache::new(
            true,
            2,
            Arc::new(ChangeFeed::new(generation::Counters::Process)),
        );
        let day = (
            datetime!(2026-12-14 00:00 UTC),
            datetime!(2026-12-15 00:00 UTC),
        );
        let ids = [PatientId::new(), PatientId::new(), PatientId::new()];
        for id in ids {
            cache.keep(id, Arc::new(served(generation::plan(id), day)));
        }
        let at = datetime!(2026-12-14 12:00 UTC);
        let held = ids
            .iter()
            .filter(|id| cache.lookup(**id, generation::plan(**id), at).is_some())
            .count();
        assert_eq!(held, 2);
        assert!(cache.lookup(ids[2], generation::plan(ids[2]), at).is_some());
    }
}
