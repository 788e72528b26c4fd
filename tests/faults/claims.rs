//! Whose claim a running job is, for the replica test: the schema names no claimer, so server A
//! (the one the test kills) gets a lease of its own, shorter than B's and W's, and a claim
//! writes `lease_until` = its start + the claimer's lease. [`claimer`] reads a running row
//! back; [`watch`] reads every claim soon after it is made, before renewals blur it.
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use sqlx::AnyPool;
use time::OffsetDateTime;
use time::format_description::well_known::Rfc3339;

/// A's lease (s): short, so the job it dies with is taken back within seconds.
pub const LEASE_A: u64 = 5;
/// B's and W's lease (s): above what A's can grow to before a claim is first seen.
pub const LEASE_OTHERS: u64 = 15;

/// Which process holds a running job's claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claimer {
    A,
    /// B or W.
    Other,
    Unknown,
}

/// A running job as the database shows it.
#[derive(Debug, Clone, sqlx::FromRow)]
pub struct Running {
    pub id: String,
    pub patient_id: String,
    pub attempts: i64,
    pub started_at: String,
    pub lease_until: String,
}

fn at(text: &str) -> OffsetDateTime {
    OffsetDateTime::parse(text, &Rfc3339).unwrap_or_else(|e| panic!("{text}: {e}"))
}

/// Who claimed `job`, seen at `now`. A claim sets `lease_until` to the claimer's start plus its
/// own lease, and each renewal to the renewal's time plus that lease, so `lease_until -
/// started_at` is B's or W's lease or more, and at most A's lease plus the job's age on A.
/// Under `LEASE_OTHERS` it is A's; above A's bound it is not; in between (a job first seen when
/// it had run on for seconds) it cannot be told.
pub fn claimer(job: &Running, now: OffsetDateTime) -> Claimer {
    let started = at(&job.started_at);
    let lease = (at(&job.lease_until) - started).as_seconds_f64();
    let age = (now - started).as_seconds_f64();
    if lease < LEASE_OTHERS as f64 - 0.5 {
        Claimer::A
    } else if lease > LEASE_A as f64 + age + 0.5 {
        Claimer::Other
    } else {
        Claimer::Unknown
    }
}

pub async fn running(pool: &AnyPool) -> Vec<Running> {
    sqlx::query_as(
        "SELECT id, patient_id, attempts, started_at, lease_until FROM inference_jobs \
         WHERE state = 'running'",
    )
    .fetch_all(pool)
    .await
    .unwrap()
}

/// The claimer of every (job, attempt) seen running, from its first sighting that tells.
#[derive(Clone, Default)]
pub struct Claims(Arc<Mutex<HashMap<(String, i64), Claimer>>>);

impl Claims {
    /// Whose claim `job` is: as first told by the watcher, else as its row tells now.
    pub fn whose(&self, job: &Running) -> Claimer {
        let known = self
            .0
            .lock()
            .unwrap()
            .get(&(job.id.clone(), job.attempts))
            .copied();
        match known {
            Some(by) if by != Claimer::Unknown => by,
            _ => claimer(job, OffsetDateTime::now_utc()),
        }
    }

    fn saw(&self, job: &Running, by: Claimer) {
        let mut seen = self.0.lock().unwrap();
        let e = seen.entry((job.id.clone(), job.attempts)).or_insert(by);
        if *e == Claimer::Unknown {
            *e = by;
        }
    }
}

/// Looks at the running jobs every 100 ms, so each claim is seen well within A's first
/// renewal; abort the task to stop.
pub fn watch(pool: AnyPool) -> (Claims, tokio::task::JoinHandle<()>) {
    let claims = Claims::default();
    let seen = claims.clone();
    let task = tokio::spawn(async move {
        loop {
            let jobs = running(&pool).await;
            let now = OffsetDateTime::now_utc();
            for j in &jobs {
                seen.saw(j, claimer(j, now));
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    });
    (claims, task)
}
