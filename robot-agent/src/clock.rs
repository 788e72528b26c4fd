//! Session time: the wall clock, optionally accelerated for simulated demos and tests.
//!
//! With `speed` s, one real second counts as s session seconds: a simulated 600 s session at
//! `--speed 1000` takes 0.6 s. Timestamps advance at the same rate from the moment the clock was
//! made, so a log's durations and gaps stay consistent with each other.
use std::time::{Duration, Instant};

use time::OffsetDateTime;

/// A possibly accelerated clock.
#[derive(Debug, Clone)]
pub struct Clock {
    speed: f64,
    real_origin: Instant,
    wall_origin: OffsetDateTime,
}

impl Clock {
    /// A clock running `speed` times faster than real time (1.0 is real time).
    pub fn new(speed: f64) -> Self {
        Clock {
            speed: if speed.is_finite() && speed > 0.0 {
                speed
            } else {
                1.0
            },
            real_origin: Instant::now(),
            wall_origin: OffsetDateTime::now_utc(),
        }
    }

    /// The acceleration factor.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Session seconds since the clock was made.
    pub fn elapsed_s(&self) -> f64 {
        self.real_origin.elapsed().as_secs_f64() * self.speed
    }

    /// The current (accelerated) time.
    pub fn now(&self) -> OffsetDateTime {
        self.wall_origin + time::Duration::seconds_f64(self.elapsed_s())
    }

    /// Let `session_s` session seconds pass.
    pub fn sleep(&self, session_s: f64) {
        if session_s > 0.0 && session_s.is_finite() {
            std::thread::sleep(Duration::from_secs_f64(session_s / self.speed));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_accelerated_clock_runs_ahead_by_its_speed() {
        let c = Clock::new(1000.0);
        let t0 = c.now();
        c.sleep(50.0); // 50 ms of real time
        let dt = (c.now() - t0).as_seconds_f64();
        assert!(dt >= 50.0, "{dt}");
    }

    #[test]
    fn a_nonsense_speed_falls_back_to_real_time() {
        assert_eq!(Clock::new(0.0).speed(), 1.0);
        assert_eq!(Clock::new(f64::NAN).speed(), 1.0);
    }
}
