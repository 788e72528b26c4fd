//! The duration part of the planner: D(elapsed, m), the best return of the duration buckets
//! (`act.dur`) and elapsed-time buckets (`T`) over exactly m more activities that keep the
//! session running, a dynamic programme on the 15 s grid of the representative seconds.
use super::lattice::KeyMap;
use crate::features::{DurationBucket, GAMMA, time_bucket};

/// Shortest representative activity, seconds: bounds the number of activities left.
pub(super) const MIN_ACTIVITY_S: f64 = 45.0;
/// Grid of the representative seconds (45, 90, 150, 210 are multiples of 15).
const GRID_S: f64 = 15.0;

/// Maximum number of activities that can still start from `elapsed` (each at least 45 s).
pub fn activities_left(elapsed_s: f64, session_length_s: f64) -> usize {
    if elapsed_s >= session_length_s {
        0
    } else {
        ((session_length_s - elapsed_s) / MIN_ACTIVITY_S).ceil() as usize
    }
}

/// The duration part on the 15 s grid from one starting elapsed time.
pub(super) struct DurTable {
    /// `d[k * (need + 1) + m]`: best return of m more activities from elapsed e0 + 15k.
    d: Vec<f64>,
    need: usize,
}

pub(super) struct DurationPart {
    pub(super) w_dur: [f64; 4],
    pub(super) w_t: [f64; 11],
    pub(super) length: f64,
    pub(super) tables: KeyMap<u64, DurTable>,
}

impl DurationPart {
    pub(super) fn step_reward(&self, elapsed: f64, b: DurationBucket) -> f64 {
        self.w_dur[b.index()] + self.w_t[time_bucket(elapsed + b.representative_seconds())]
    }

    fn table(&mut self, e0: f64) -> &DurTable {
        let key = e0.to_bits();
        if !self.tables.contains_key(&key) {
            if self.tables.len() > 4096 {
                self.tables.clear();
            }
            let need = activities_left(e0, self.length);
            let kmax = if e0 >= self.length {
                1
            } else {
                ((self.length - e0) / GRID_S).ceil() as usize + 1
            };
            let stride = need + 1;
            let mut d = vec![f64::NEG_INFINITY; kmax * stride];
            for k in (0..kmax).rev() {
                let e = e0 + GRID_S * k as f64;
                d[k * stride] = 0.0;
                if e >= self.length {
                    continue;
                }
                for m in 1..=need {
                    let mut best = f64::NEG_INFINITY;
                    for b in DurationBucket::ALL {
                        let step = (b.representative_seconds() / GRID_S) as usize;
                        let r = self.step_reward(e, b);
                        let rest = if m == 1 {
                            0.0
                        } else if e + b.representative_seconds() >= self.length || k + step >= kmax
                        {
                            f64::NEG_INFINITY
                        } else {
                            d[(k + step) * stride + m - 1]
                        };
                        best = best.max(r + GAMMA * rest);
                    }
                    d[k * stride + m] = best;
                }
            }
            self.tables.insert(key, DurTable { d, need });
        }
        &self.tables[&key]
    }

    pub(super) fn values(&mut self, e0: f64, need: usize, out: &mut Vec<f64>) {
        out.clear();
        let t = self.table(e0);
        out.extend((0..=need).map(|m| {
            if m <= t.need {
                t.d[m]
            } else {
                f64::NEG_INFINITY
            }
        }));
    }

    pub(super) fn path(&mut self, e0: f64, m: usize) -> Vec<DurationBucket> {
        let length = self.length;
        let w_dur = self.w_dur;
        let w_t = self.w_t;
        let t = self.table(e0);
        let stride = t.need + 1;
        let kmax = t.d.len() / stride;
        let mut out = Vec::with_capacity(m);
        let mut k = 0usize;
        for left in (1..=m).rev() {
            let e = e0 + GRID_S * k as f64;
            let mut best = (f64::NEG_INFINITY, DurationBucket::D0);
            for b in DurationBucket::ALL {
                let step = (b.representative_seconds() / GRID_S) as usize;
                let r = w_dur[b.index()] + w_t[time_bucket(e + b.representative_seconds())];
                let rest = if left == 1 {
                    0.0
                } else if e + b.representative_seconds() >= length || k + step >= kmax {
                    f64::NEG_INFINITY
                } else {
                    t.d[(k + step) * stride + left - 1]
                };
                if r + GAMMA * rest > best.0 {
                    best = (r + GAMMA * rest, b);
                }
            }
            out.push(best.1);
            k += (best.1.representative_seconds() / GRID_S) as usize;
        }
        out
    }
}
