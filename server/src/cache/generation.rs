//! Change counters for what the hot-path caches hold: a write that changes what a patient's
//! plan is computed from, or who may authenticate, commits through one of the helpers here,
//! which bump the counter after the commit. A cache entry remembers the counters it was built
//! at and is served only while they are unchanged.
//!
//! Why after the commit: a poll reads the counter, then computes from the database; if the
//! counter were bumped inside the writing transaction, a poll could read the new counter and
//! still see the old rows, and its entry would look current. Bumped after the commit, a poll
//! that read the old counter stores an entry that is already stale (recomputed next time), and
//! one that read the new counter saw the committed rows.
//!
//! Why process-wide: the writers are service functions over the pool and the inference
//! workers, which hold no `AppState`. Every counter is keyed by a random id (or counts a rare,
//! clinic-wide change), so servers sharing a process (the tests) only ever cost one another a
//! recomputation.
//!
//! Several replicas on one database (issue 15): the same helpers are the one place to also
//! bump a row in the writing transaction (`plan_inputs (patient_id PRIMARY KEY, generation)`,
//! plus one clinic-wide row for the catalogue and for revocations); a replica then checks its
//! entry with one indexed read of those rows per request (or of their maximum every second),
//! instead of the in-process counters read here.
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{LazyLock, RwLock};

use sqlx::{Any, Transaction};

use crate::domain::PatientId;

/// Values handed out to changes; 0 means "never changed".
static CLOCK: AtomicU64 = AtomicU64::new(1);
/// The last catalogue change (options, advice sets): every plan shows the catalogue.
static CATALOGUE: AtomicU64 = AtomicU64::new(0);
/// The last revocation: robot authentication entries older than it are not served.
static ACCESS: AtomicU64 = AtomicU64::new(0);
/// The last change of each patient's own plan inputs (goals, sessions, model, record).
static PATIENTS: LazyLock<RwLock<HashMap<PatientId, u64>>> = LazyLock::new(Default::default);

fn tick() -> u64 {
    CLOCK.fetch_add(1, Ordering::SeqCst)
}

/// The counters a patient's plan depends on, as read before computing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanGeneration {
    catalogue: u64,
    patient: u64,
}

/// The plan counters of `patient` now.
pub fn plan(patient: PatientId) -> PlanGeneration {
    let patient = PATIENTS
        .read()
        .unwrap_or_else(|e| e.into_inner())
        .get(&patient)
        .copied()
        .unwrap_or(0);
    PlanGeneration {
        catalogue: CATALOGUE.load(Ordering::SeqCst),
        patient,
    }
}

/// The revocation counter now.
pub fn access() -> u64 {
    ACCESS.load(Ordering::SeqCst)
}

/// What `patient`'s plan is computed from changed (committed already).
pub fn patient_changed(patient: PatientId) {
    let at = tick();
    PATIENTS
        .write()
        .unwrap_or_else(|e| e.into_inner())
        .insert(patient, at);
}

/// The catalogue changed (committed already): every patient's plan shows it.
pub fn catalogue_changed() {
    CATALOGUE.store(tick(), Ordering::SeqCst);
}

/// A robot token stopped being valid (committed already).
pub fn access_changed() {
    ACCESS.store(tick(), Ordering::SeqCst);
}

/// Commits a write to what `patient`'s plan is computed from: a goal, a session, the current
/// model, the patient's record.
pub async fn commit_patient(tx: Transaction<'_, Any>, patient: PatientId) -> sqlx::Result<()> {
    tx.commit().await?;
    patient_changed(patient);
    Ok(())
}

/// Commits a catalogue change (an option added or retired, an advice set created).
pub async fn commit_catalogue(tx: Transaction<'_, Any>) -> sqlx::Result<()> {
    tx.commit().await?;
    catalogue_changed();
    Ok(())
}

/// Commits a revocation of robot access.
pub async fn commit_access(tx: Transaction<'_, Any>) -> sqlx::Result<()> {
    tx.commit().await?;
    access_changed();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_moves_only_its_own_counters() {
        let (a, b) = (PatientId::new(), PatientId::new());
        let (a0, b0) = (plan(a), plan(b));
        patient_changed(a);
        assert_ne!(plan(a), a0);
        assert_eq!(plan(b), b0);
        let (a1, b1) = (plan(a), plan(b));
        catalogue_changed();
        assert_ne!(plan(a), a1);
        assert_ne!(plan(b), b1);
        let before = access();
        access_changed();
        assert_ne!(access(), before);
    }
}
