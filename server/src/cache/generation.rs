//! Change counters for what the hot-path caches hold: a write that changes what a patient's
//! plan is computed from, or who may authenticate, commits through one of the helpers here. A
//! cache entry remembers the counters it was built at and is served only while they are
//! unchanged.
//!
//! Two sets of counters, because two kinds of writer exist:
//!
//! - **In this process** (atomics, moved after the commit): enough when this server is the only
//!   process writing its database (SQLite with its own workers, the README's default). Costs
//!   nothing per request.
//! - **In the database** (`change_counters`, moved inside the writing transaction): read on every
//!   cached request when other processes write the same database too (PostgreSQL replicas, or an
//!   API-only SQLite server beside a `server worker`; see [`Counters`]). One indexed read per
//!   request makes a goal edit, a new model or a revocation on another replica visible on the
//!   very next poll, with no message bus to lose or reconnect.
//!
//! Why the in-process counters move after the commit: a poll reads the counter, then computes
//! from the database; if the counter moved inside the writing transaction, a poll could read the
//! new counter and still see the old rows, and its entry would look current. Moved after the
//! commit, a poll that read the old counter stores an entry that is already stale (recomputed
//! next time), and one that read the new counter saw the committed rows. The database counters
//! move with the rows they describe, atomically, which gives the same guarantee: a poll that
//! read the new counter reads the new rows in its later statements.
//!
//! Why the in-process counters are process-wide: the writers are service functions over the
//! pool and the inference workers, which hold no `AppState`. Every counter is keyed by a random
//! id (or counts a rare, clinic-wide change), so servers sharing a process (the tests) only ever
//! cost one another a recomputation.
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{LazyLock, RwLock};

use sqlx::{Any, AnyConnection, AnyPool, Transaction};

use crate::domain::PatientId;

/// Values handed out to changes; 0 means "never changed".
static CLOCK: AtomicU64 = AtomicU64::new(1);
/// The last catalogue change (options, advice sets): every plan shows the catalogue.
static CATALOGUE: AtomicU64 = AtomicU64::new(0);
/// The last revocation: robot authentication entries older than it are not served.
static ACCESS: AtomicU64 = AtomicU64::new(0);
/// The last change of each patient's own plan inputs (goals, sessions, model, record).
static PATIENTS: LazyLock<RwLock<HashMap<PatientId, u64>>> = LazyLock::new(Default::default);

/// The database scopes of the clinic-wide counters (a patient's is [`patient_scope`]).
const CATALOGUE_SCOPE: &str = "catalogue";
const ACCESS_SCOPE: &str = "access";

fn patient_scope(patient: PatientId) -> String {
    format!("patient:{patient}")
}

fn tick() -> u64 {
    CLOCK.fetch_add(1, Ordering::SeqCst)
}

/// Which counters a server checks its cache entries against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Counters {
    /// This process's only: it is the one process writing the database.
    Process,
    /// This process's and the database's: other processes write the database too.
    Shared,
}

impl Counters {
    /// On PostgreSQL any number of replicas and workers may share the database. On SQLite a
    /// server with workers of its own owns the file (at start-up it takes back every running
    /// job as its own), while one with none (`--workers 0`) runs beside a `server worker`,
    /// whose models it must see.
    pub fn for_server(backend: crate::db::Backend, workers: Option<usize>) -> Counters {
        match (backend, workers) {
            (crate::db::Backend::Postgres, _) | (_, Some(0)) => Counters::Shared,
            _ => Counters::Process,
        }
    }
}

/// The counters a patient's plan depends on, as read before computing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanGeneration {
    catalogue: u64,
    patient: u64,
    /// The database's (patient, catalogue) counters under [`Counters::Shared`]; else zeros.
    stored: (i64, i64),
}

/// The plan counters of `patient` in this process now.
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
        stored: (0, 0),
    }
}

/// The plan counters of `patient` now, the database's too under [`Counters::Shared`].
pub async fn plan_now(
    pool: &AnyPool,
    counters: Counters,
    patient: PatientId,
) -> sqlx::Result<PlanGeneration> {
    let mut generation = plan(patient);
    if counters == Counters::Shared {
        // One row at most per scope; a scope never changed has none (0).
        generation.stored = sqlx::query_as(
            "SELECT COALESCE(MAX(CASE WHEN scope = $1 THEN counter END), 0), \
             COALESCE(MAX(CASE WHEN scope = $2 THEN counter END), 0) \
             FROM change_counters WHERE scope IN ($1, $2)",
        )
        .bind(patient_scope(patient))
        .bind(CATALOGUE_SCOPE)
        .fetch_one(pool)
        .await?;
    }
    Ok(generation)
}

/// The revocation counters, as read before authenticating from memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Access {
    local: u64,
    /// The database's under [`Counters::Shared`]; else 0.
    stored: i64,
}

/// The revocation counter in this process now.
pub fn access() -> Access {
    Access {
        local: ACCESS.load(Ordering::SeqCst),
        stored: 0,
    }
}

/// The revocation counters now, the database's too under [`Counters::Shared`].
pub async fn access_now(pool: &AnyPool, counters: Counters) -> sqlx::Result<Access> {
    let mut access = access();
    if counters == Counters::Shared {
        access.stored = sqlx::query_scalar(
            "SELECT COALESCE(MAX(counter), 0) FROM change_counters WHERE scope = $1",
        )
        .bind(ACCESS_SCOPE)
        .fetch_one(pool)
        .await?;
    }
    Ok(access)
}

/// What `patient`'s plan is computed from changed (committed already), as seen by this
/// process; [`commit_patient`] also tells the other processes.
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

/// Moves the database counter of `scope`, inside the writing transaction.
async fn bump(conn: &mut AnyConnection, scope: &str) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO change_counters (scope, counter) VALUES ($1, 1) \
         ON CONFLICT (scope) DO UPDATE SET counter = change_counters.counter + 1",
    )
    .bind(scope)
    .execute(conn)
    .await?;
    Ok(())
}

/// Commits a write to what `patient`'s plan is computed from: a goal, a session, the current
/// model, the patient's record.
pub async fn commit_patient(mut tx: Transaction<'_, Any>, patient: PatientId) -> sqlx::Result<()> {
    bump(&mut tx, &patient_scope(patient)).await?;
    tx.commit().await?;
    patient_changed(patient);
    Ok(())
}

/// Commits a catalogue change (an option added or retired, an advice set created).
pub async fn commit_catalogue(mut tx: Transaction<'_, Any>) -> sqlx::Result<()> {
    bump(&mut tx, CATALOGUE_SCOPE).await?;
    tx.commit().await?;
    catalogue_changed();
    Ok(())
}

/// Commits a revocation of robot access.
pub async fn commit_access(mut tx: Transaction<'_, Any>) -> sqlx::Result<()> {
    bump(&mut tx, ACCESS_SCOPE).await?;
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
