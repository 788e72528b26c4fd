//! The shared application state handed to every handler.
use std::sync::Arc;
use std::time::Duration;

use sqlx::AnyPool;

use crate::auth::rate_limit::{Limits, LoginLimiter};
use crate::config::Config;

/// Cheap to clone; later features add their handles (job queue, …) here.
#[derive(Clone)]
pub struct AppState {
    pub db: AnyPool,
    pub config: Arc<Config>,
    pub login_limiter: Arc<LoginLimiter>,
    /// Wakes the inference workers when a job is queued.
    pub jobs: crate::inference::JobQueue,
    /// Served plans and robot tokens kept in memory (`cache`).
    pub caches: Arc<crate::cache::Caches>,
}

impl AppState {
    pub fn new(config: Config, db: AnyPool) -> Self {
        let login_limiter = Arc::new(LoginLimiter::new(Limits {
            per_pair: config.login_max_failures,
            per_username: config.login_max_failures_per_user,
            per_address: config.login_max_failures_per_address,
            window: Duration::from_secs(config.login_window_s),
        }));
        let caches = Arc::new(crate::cache::Caches::new(
            !config.no_cache,
            config.plan_cache_entries,
        ));
        AppState {
            db,
            caches,
            config: Arc::new(config),
            login_limiter,
            jobs: crate::inference::JobQueue::default(),
        }
    }
}
