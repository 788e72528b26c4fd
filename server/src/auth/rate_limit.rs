//! Failed-login counting per client address and username.
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Allows at most `max_failures` failed logins per key within `window`.
#[derive(Debug)]
pub struct LoginLimiter {
    max_failures: u32,
    window: Duration,
    failures: Mutex<HashMap<String, Vec<Instant>>>,
}

impl LoginLimiter {
    pub fn new(max_failures: u32, window: Duration) -> Self {
        LoginLimiter {
            max_failures,
            window,
            failures: Mutex::new(HashMap::new()),
        }
    }

    fn recent(&self, list: &mut Vec<Instant>, now: Instant) {
        list.retain(|t| now.duration_since(*t) < self.window);
    }

    /// Whether another attempt for `key` may be made now.
    pub fn allows(&self, key: &str) -> bool {
        let now = Instant::now();
        let mut map = self.failures.lock().expect("limiter lock");
        match map.get_mut(key) {
            Some(list) => {
                self.recent(list, now);
                (list.len() as u32) < self.max_failures
            }
            None => true,
        }
    }

    /// Counts a failed attempt.
    pub fn record_failure(&self, key: &str) {
        let now = Instant::now();
        let mut map = self.failures.lock().expect("limiter lock");
        if map.len() > 10_000 {
            // Bound memory under a flood of distinct keys: drop keys with no recent failure.
            map.retain(|_, list| {
                list.retain(|t| now.duration_since(*t) < self.window);
                !list.is_empty()
            });
        }
        map.entry(key.to_string()).or_default().push(now);
    }

    /// Forgets failures after a successful login.
    pub fn clear(&self, key: &str) {
        self.failures.lock().expect("limiter lock").remove(key);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limiter_blocks_after_max_failures_and_clears_on_success() {
        let l = LoginLimiter::new(2, Duration::from_secs(60));
        assert!(l.allows("k"));
        l.record_failure("k");
        assert!(l.allows("k"));
        l.record_failure("k");
        assert!(!l.allows("k"));
        assert!(l.allows("other"));
        l.clear("k");
        assert!(l.allows("k"));
    }
}
