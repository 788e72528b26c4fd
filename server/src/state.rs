//! The shared application state handed to every handler.
use std::sync::Arc;
use std::time::Duration;

use sqlx::AnyPool;

use crate::auth::rate_limit::{Limits, LoginLimiter};
use crate::config::Config;

/// The state every request gets: one `Arc`, so a clone is one atomic increment (axum clones it
/// into each middleware and handler that asks for it; five `Arc`s cloned and dropped per layer
/// were visible in a plan poll's profile, issue 14). Fields are reached through `Deref`.
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

/// What [`AppState`] shares; later features add their handles here.
pub struct Shared {
    pub db: AnyPool,
    pub config: Arc<Config>,
    pub login_limiter: Arc<LoginLimiter>,
    /// Wakes the inference workers when a job is queued.
    pub jobs: crate::inference::JobQueue,
    /// Served plans and robot tokens kept in memory (`cache`).
    pub caches: Arc<crate::cache::Caches>,
}

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    pub fn new(config: Config, db: AnyPool) -> Self {
        let login_limiter = Arc::new(LoginLimiter::new(Limits {
            per_pair: config.login_max_failures,
            per_username: config.login_max_failures_per_user,
            per_address: config.login_max_failures_per_address,
            window: Duration::from_secs(config.login_window_s),
        }));
        let counters =
            crate::cache::generation::Counters::for_server(crate::db::backend(&db), config.workers);
        let caches = Arc::new(crate::cache::Caches::new(
            !config.no_cache,
            config.plan_cache_entries,
            counters,
        ));
        AppState(Arc::new(Shared {
            db,
            caches,
            config: Arc::new(config),
            login_limiter,
            jobs: crate::inference::JobQueue::default(),
        }))
    }
}
