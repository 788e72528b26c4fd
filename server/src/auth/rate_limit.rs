//! Failed-login counting: per client address and username, per username across addresses and per
//! address across usernames, each within one sliding window.
//!
//! An attempt is checked and counted in one step under one lock ([`LoginLimiter::begin`]), before
//! the password is verified, so simultaneous guesses cannot all pass the check before any of them
//! is counted. A successful login takes its own attempt back ([`Attempt::succeeded`]).
use std::collections::{HashMap, VecDeque};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How many failed attempts each key may have within `window`.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Per (client address, username).
    pub per_pair: u32,
    /// Per username, whatever the address (a spray from many addresses at one account).
    pub per_username: u32,
    /// Per client address, whatever the username (one address trying many accounts).
    pub per_address: u32,
    pub window: Duration,
}

/// Beyond this many keys, keys with no attempt left in the window are dropped (bounds memory
/// under a flood of distinct usernames or addresses).
const PRUNE_ABOVE: usize = 10_000;

#[derive(Debug, Default)]
struct Counts {
    pairs: HashMap<(String, String), VecDeque<Instant>>,
    usernames: HashMap<String, VecDeque<Instant>>,
    addresses: HashMap<String, VecDeque<Instant>>,
}

/// The limiter shared by the API and the login page.
#[derive(Debug)]
pub struct LoginLimiter {
    limits: Limits,
    counts: Mutex<Counts>,
}

/// Refused: one of the limits is reached.
#[derive(Debug, PartialEq, Eq)]
pub struct Limited;

/// An attempt that was allowed and is already counted as a failure; dropping it keeps it
/// counted, [`Attempt::succeeded`] takes it back.
#[derive(Debug)]
#[must_use = "an attempt stays counted as a failure unless it succeeded"]
pub struct Attempt<'a> {
    limiter: &'a LoginLimiter,
    client: String,
    username: String,
    at: Instant,
}

fn expire(list: &mut VecDeque<Instant>, now: Instant, window: Duration) {
    while list
        .front()
        .is_some_and(|t| now.duration_since(*t) >= window)
    {
        list.pop_front();
    }
}

fn recent<K: std::hash::Hash + Eq>(
    map: &mut HashMap<K, VecDeque<Instant>>,
    key: &K,
    now: Instant,
    window: Duration,
) -> u32 {
    map.get_mut(key).map_or(0, |list| {
        expire(list, now, window);
        u32::try_from(list.len()).unwrap_or(u32::MAX)
    })
}

fn prune<K: std::hash::Hash + Eq>(
    map: &mut HashMap<K, VecDeque<Instant>>,
    now: Instant,
    window: Duration,
) {
    if map.len() > PRUNE_ABOVE {
        map.retain(|_, list| {
            expire(list, now, window);
            !list.is_empty()
        });
    }
}

fn take_back<K: std::hash::Hash + Eq>(
    map: &mut HashMap<K, VecDeque<Instant>>,
    key: &K,
    at: Instant,
) {
    if let Some(list) = map.get_mut(key) {
        if let Some(i) = list.iter().position(|t| *t == at) {
            list.remove(i);
        }
        if list.is_empty() {
            map.remove(key);
        }
    }
}

impl LoginLimiter {
    pub fn new(limits: Limits) -> Self {
        LoginLimiter {
            limits,
            counts: Mutex::new(Counts::default()),
        }
    }

    /// Checks every limit for an attempt from `client` at `username` and, if none is reached,
    /// counts it, in one step.
    pub fn begin(&self, client: &str, username: &str) -> Result<Attempt<'_>, Limited> {
        let now = Instant::now();
        let Limits {
            per_pair,
            per_username,
            per_address,
            window,
        } = self.limits;
        let mut counts = self.counts.lock().expect("limiter lock");
        let c = &mut *counts;
        prune(&mut c.pairs, now, window);
        prune(&mut c.usernames, now, window);
        prune(&mut c.addresses, now, window);
        let pair = (client.to_string(), username.to_string());
        if recent(&mut c.pairs, &pair, now, window) >= per_pair
            || recent(&mut c.usernames, &pair.1, now, window) >= per_username
            || recent(&mut c.addresses, &pair.0, now, window) >= per_address
        {
            return Err(Limited);
        }
        c.usernames
            .entry(pair.1.clone())
            .or_default()
            .push_back(now);
        c.addresses
            .entry(pair.0.clone())
            .or_default()
            .push_back(now);
        c.pairs.entry(pair).or_default().push_back(now);
        Ok(Attempt {
            limiter: self,
            client: client.to_string(),
            username: username.to_string(),
            at: now,
        })
    }
}

impl Attempt<'_> {
    /// The login succeeded: forget this pair's failures and take this attempt back from the
    /// username's and the address's counts (other addresses' failures at this username stay).
    pub fn succeeded(self) {
        let mut counts = self.limiter.counts.lock().expect("limiter lock");
        counts
            .pairs
            .remove(&(self.client.clone(), self.username.clone()));
        take_back(&mut counts.usernames, &self.username, self.at);
        take_back(&mut counts.addresses, &self.client, self.at);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limiter(per_pair: u32, per_username: u32, per_address: u32) -> LoginLimiter {
        LoginLimiter::new(Limits {
            per_pair,
            per_username,
            per_address,
            window: Duration::from_secs(60),
        })
    }

    #[test]
    fn the_limiter_blocks_after_max_failures_and_clears_on_success() {
        let l = limiter(2, 100, 100);
        drop(l.begin("a", "k").unwrap());
        let second = l.begin("a", "k").unwrap();
        assert_eq!(l.begin("a", "k").unwrap_err(), Limited);
        assert!(l.begin("a", "other").is_ok());
        second.succeeded();
        assert!(l.begin("a", "k").is_ok());
    }

    #[test]
    fn simultaneous_attempts_get_no_more_checks_than_the_limit() {
        let l = limiter(5, 100, 100);
        let allowed = std::sync::atomic::AtomicU32::new(0);
        std::thread::scope(|s| {
            for _ in 0..40 {
                s.spawn(|| {
                    if let Ok(attempt) = l.begin("10.0.0.1", "therapist") {
                        allowed.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        // Hold the attempt as a slow password check would.
                        std::thread::sleep(Duration::from_millis(20));
                        drop(attempt);
                    }
                });
            }
        });
        assert_eq!(allowed.into_inner(), 5);
    }

    #[test]
    fn one_username_from_many_addresses_is_limited_across_them() {
        let l = limiter(5, 10, 100);
        let allowed = (0..10)
            .flat_map(|a| (0..5).map(move |i| (a, i)))
            .filter(|(a, _)| l.begin(&format!("127.0.0.{a}"), "admin").is_ok())
            .count();
        assert_eq!(allowed, 10);
        assert!(l.begin("127.0.0.99", "therapist").is_ok());
    }

    #[test]
    fn one_address_trying_many_usernames_is_limited_across_them() {
        let l = limiter(5, 10, 20);
        let allowed = (0..32)
            .filter(|i| l.begin("127.0.0.1", &format!("user{i}")).is_ok())
            .count();
        assert_eq!(allowed, 20);
        assert!(l.begin("127.0.0.2", "user0").is_ok());
    }

    #[test]
    fn a_success_takes_back_only_its_own_attempt() {
        let l = limiter(5, 3, 100);
        drop(l.begin("a", "u").unwrap());
        drop(l.begin("b", "u").unwrap());
        l.begin("c", "u").unwrap().succeeded();
        assert!(l.begin("d", "u").is_ok());
        assert_eq!(l.begin("e", "u").unwrap_err(), Limited);
    }

    #[test]
    fn attempts_older_than_the_window_no_longer_count() {
        let l = LoginLimiter::new(Limits {
            per_pair: 1,
            per_username: 1,
            per_address: 1,
            window: Duration::from_millis(30),
        });
        drop(l.begin("a", "u").unwrap());
        assert!(l.begin("a", "u").is_err());
        std::thread::sleep(Duration::from_millis(40));
        assert!(l.begin("a", "u").is_ok());
    }
}
