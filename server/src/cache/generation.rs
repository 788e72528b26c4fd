//! Change counters for what the hot-path caches hold: a write that changes what a patient's
//! plan is computed from, or who may authenticate, commits through one of the helpers here. A
//! cache entry remembers the counters it was built at and is served only while they are
//! unchanged.
//!
//! The counters a cache entry is checked against live in this process (atomics, moved after
//! each commit). That is enough when this server is the only process writing its database
//! (SQLite with its own workers, the README's default), and costs nothing per request. When
//! other processes write the same database too (PostgreSQL replicas, or an API-only SQLite server
//! beside a `server worker`; see [`Counters`]), every change also moves a row of
//! `change_counters` inside its own transaction, to one clinic-wide sequence (the largest
//! counter + 1: the writers hold the one write lock, so the sequence is the commit order). A
//! cached request first syncs ([`ChangeFeed::sync`]): it reads the sequence's largest value and, when that moved,
//! the rows above what this process has seen, and moves the in-process counters of their scopes,
//! so an entry built before a change made anywhere is not served after it.
//!
//! Why a sync serves several requests: a request needs a read of the sequence that *started
//! after it arrived* (then every change committed before it arrived is seen), not one of its own.
//! Reads run one at a time, and a request that waited for one which started after it arrived
//! takes its result. At low load that is one indexed read per request; under load (where it
//! matters) one read serves every request that arrived before it started: a read through sqlx
//! costs about 90 µs of CPU on SQLite, twice a plain cached poll.
//!
//! Why the in-process counters move after the commit: a poll reads the counter, then computes
//! from the database; if the counter moved inside the writing transaction, a poll could read the
//! new counter and still see the old rows, and its entry would look current. Moved after the
//! commit, a poll that read the old counter stores an entry that is already stale (recomputed
//! next time), and one that read the new counter saw the committed rows. A sync moves them only
//! for changes it read as committed, which keeps that order.
//!
//! Why the in-process counters are process-wide: the writers are service functions over the
//! pool and the inference workers, which hold no `AppState`. Every counter is keyed by a random
//! id (or counts a rare, clinic-wide change), so servers sharing a process (the tests) only ever
//! cost one another a recomputation.
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{LazyLock, RwLock};
use std::time::Instant;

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
const PATIENT_PREFIX: &str = "patient:";

fn patient_scope(patient: PatientId) -> String {
    format!("{PATIENT_PREFIX}{patient}")
}

fn tick() -> u64 {
    CLOCK.fetch_add(1, Ordering::SeqCst)
}

/// Which counters a server checks its cache entries against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Counters {
    /// This process's only: it is the one process writing the database.
    Process,
    /// This process's, after a [`ChangeFeed::sync`] with the database's: other processes write
    /// it too.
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

/// One server's view of its database's change sequence (one per server, not per process: the
/// tests run servers over different databases in one process).
pub struct ChangeFeed {
    counters: Counters,
    seen: tokio::sync::Mutex<Seen>,
}

/// What a server has read of its database's sequence.
struct Seen {
    /// The largest counter applied; `None` before the first read.
    counter: Option<i64>,
    /// When the last completed read started.
    read_started: Option<Instant>,
}

impl ChangeFeed {
    pub fn new(counters: Counters) -> Self {
        ChangeFeed {
            counters,
            seen: tokio::sync::Mutex::new(Seen {
                counter: None,
                read_started: None,
            }),
        }
    }

    /// Brings this process's counters up to every change the database committed before this
    /// call, when other processes write it (nothing to do otherwise): read here, or by a read
    /// that started after this call while it waited for that read.
    pub async fn sync(&self, pool: &AnyPool) -> sqlx::Result<()> {
        if self.counters == Counters::Process {
            return Ok(());
        }
        let arrived = Instant::now();
        let mut seen = self.seen.lock().await;
        if seen.read_started.is_some_and(|t| t >= arrived) {
            return Ok(());
        }
        let started = Instant::now();
        let newest: i64 =
            sqlx::query_scalar("SELECT COALESCE(MAX(counter), 0) FROM change_counters")
                .fetch_one(pool)
                .await?;
        match seen.counter {
            // The first read: nothing is cached from before it (the caches start empty), so
            // only where the sequence stands matters.
            None => seen.counter = Some(newest),
            Some(known) if newest > known => {
                let changed: Vec<(String, i64)> =
                    sqlx::query_as("SELECT scope, counter FROM change_counters WHERE counter > $1")
                        .bind(known)
                        .fetch_all(pool)
                        .await?;
                for (scope, _) in &changed {
                    apply(scope);
                }
                let applied = changed.iter().map(|c| c.1).max().unwrap_or(newest);
                seen.counter = Some(known.max(applied));
            }
            Some(_) => {}
        }
        seen.read_started = Some(started);
        Ok(())
    }
}

/// Moves this process's counter of a database scope another process changed.
fn apply(scope: &str) {
    match scope {
        CATALOGUE_SCOPE => catalogue_changed(),
        ACCESS_SCOPE => access_changed(),
        _ => {
            if let Some(patient) = scope
                .strip_prefix(PATIENT_PREFIX)
                .and_then(|id| id.parse().ok())
            {
                patient_changed(patient);
            }
        }
    }
}

/// The counters a patient's plan depends on, as read before computing it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanGeneration {
    catalogue: u64,
    patient: u64,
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
    }
}

/// The revocation counter now.
pub fn access() -> u64 {
    ACCESS.load(Ordering::SeqCst)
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

/// Moves `scope` to the next value of the clinic-wide sequence, inside the writing transaction
/// (which holds the write lock, `db::begin_write`: so the sequence is the commit order).
async fn bump(conn: &mut AnyConnection, scope: &str) -> sqlx::Result<()> {
    sqlx::query(
        // `WHERE true`: SQLite reads an `ON` after a bare `SELECT … FROM t` as a join's.
        "INSERT INTO change_counters (scope, counter) \
         SELECT $1, COALESCE(MAX(counter), 0) + 1 FROM change_counters WHERE true \
         ON CONFLICT (scope) DO UPDATE SET counter = excluded.counter",
    )
    .bind(scope)
    .execute(conn)
    .await?;
    Ok(())
}

/// Commits a write to what `patient`'s plan is computed from: a goal, a session, the current
/// model, the patient's record. `tx` holds the write lock (`db::begin_write`).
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
