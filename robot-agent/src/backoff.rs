//! Exponential backoff with jitter, honouring the server's `Retry-After`.
//!
//! Many robots losing the same server at once must not come back in lockstep, so each delay is
//! drawn uniformly from the upper half of the current exponential step ("equal jitter").
use std::time::{Duration, Instant};

use rand::RngExt;

/// Retry state for one kind of request.
#[derive(Debug, Clone)]
pub struct Backoff {
    base: Duration,
    cap: Duration,
    failures: u32,
    not_before: Option<Instant>,
}

impl Backoff {
    /// Delays start near `base` and double up to `cap`.
    pub fn new(base: Duration, cap: Duration) -> Self {
        Backoff {
            base,
            cap: cap.max(base),
            failures: 0,
            not_before: None,
        }
    }

    /// A success: the next failure starts from `base` again.
    pub fn reset(&mut self) {
        self.failures = 0;
        self.not_before = None;
    }

    /// Consecutive failures so far.
    pub fn failures(&self) -> u32 {
        self.failures
    }

    /// A failure: returns the delay before the next try (at least `retry_after` when given,
    /// though never more than an hour, so a bogus header cannot park the robot).
    pub fn fail(&mut self, retry_after: Option<Duration>) -> Duration {
        let step = self
            .base
            .saturating_mul(1u32 << self.failures.min(20))
            .min(self.cap);
        self.failures = self.failures.saturating_add(1);
        let half = step / 2;
        let jitter = rand::rng().random_range(0.0..=1.0);
        let mut delay = half + half.mul_f64(jitter);
        if let Some(ra) = retry_after {
            delay = delay.max(ra.min(Duration::from_secs(3600)));
        }
        self.not_before = Some(Instant::now() + delay);
        delay
    }

    /// Whether the delay of the last failure has passed.
    pub fn ready(&self) -> bool {
        self.not_before.is_none_or(|t| Instant::now() >= t)
    }

    /// Time left until [`ready`](Self::ready).
    pub fn remaining(&self) -> Duration {
        self.not_before.map_or(Duration::ZERO, |t| {
            t.saturating_duration_since(Instant::now())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_grow_exponentially_within_jitter_bounds_and_stop_at_the_cap() {
        let mut b = Backoff::new(Duration::from_secs(1), Duration::from_secs(30));
        for (i, step) in [1u64, 2, 4, 8, 16, 30, 30].into_iter().enumerate() {
            let d = b.fail(None);
            let step = Duration::from_secs(step);
            assert!(
                d >= step / 2 && d <= step,
                "failure {i}: {d:?} not in [{:?}, {step:?}]",
                step / 2
            );
        }
    }

    #[test]
    fn retry_after_is_honoured_even_when_longer_than_the_step() {
        let mut b = Backoff::new(Duration::from_secs(1), Duration::from_secs(30));
        assert!(b.fail(Some(Duration::from_secs(120))) >= Duration::from_secs(120));
        assert!(!b.ready());
    }

    #[test]
    fn an_absurd_retry_after_is_capped_at_an_hour() {
        let mut b = Backoff::new(Duration::from_secs(1), Duration::from_secs(30));
        assert_eq!(
            b.fail(Some(Duration::from_secs(10_000_000))),
            Duration::from_secs(3600)
        );
    }

    #[test]
    fn a_success_resets_the_sequence() {
        let mut b = Backoff::new(Duration::from_millis(100), Duration::from_secs(30));
        for _ in 0..5 {
            b.fail(None);
        }
        b.reset();
        assert!(b.ready());
        assert!(b.fail(None) <= Duration::from_millis(100));
    }
}
