//! How sure a model version is, as it is stored and reported: each reported contrast of θ and
//! each k with its approximate posterior standard deviation ([`Uncertainty`], computed by
//! [`crate::laplace`]), and what one more session under each advice set is expected to teach
//! ([`NextSession`], computed by [`crate::informative`]). The contrasts are those of
//! [`crate::contrasts::Contrasts`] (the statements of the preference report), as one vector with
//! stable keys; they are linear in θ, and `contrast_rows` gives their coefficients.
use serde::{Deserialize, Serialize};

use crate::contrasts::Contrasts;
use crate::features::{DurationBucket, Group, N_FEATURES};

/// The interval level reports use (90 %).
pub const LEVEL: f64 = 0.9;

/// How the uncertainty of a model was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Laplace approximation at the likelihood estimate (its own posterior mode).
    Laplace,
    /// The same Laplace covariance of the likelihood, evaluated at the max-margin point with its
    /// fitted α (max-margin has no likelihood of its own; see `orirl/README.md`).
    LaplaceAtMaxMargin,
}

/// An estimate with its standard deviation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// What it is: a contrast key (`group.back`, `standing`, `repetition`, `duration.d1`,
    /// `session_length`, as the preference report names them) or an advice set's name (k).
    pub key: String,
    /// The model's value (θ's contrast in reward units, or k).
    pub estimate: f64,
    /// The interval's centre: the likelihood's mode near the model (see `orirl/README.md`).
    pub centre: f64,
    /// Its approximate posterior standard deviation, same units.
    pub sd: f64,
}

impl Interval {
    /// The central interval of probability `level` (normal approximation).
    pub fn bounds(&self, level: f64) -> (f64, f64) {
        let z = normal_quantile(0.5 + level / 2.0);
        (self.centre - z * self.sd, self.centre + z * self.sd)
    }

    /// Whether the interval of `level` leaves out zero ("no preference").
    pub fn excludes_zero(&self, level: f64) -> bool {
        let (lo, hi) = self.bounds(level);
        lo > 0.0 || hi < 0.0
    }
}

/// A model version's uncertainty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// How it was computed.
    pub method: Method,
    /// Every reported contrast ([`contrast_keys`] order) with its standard deviation.
    pub contrasts: Vec<Interval>,
    /// k of every advice set of the job, in the job's task order.
    pub k: Vec<Interval>,
    /// Observed choices the approximation rests on.
    pub choices: usize,
    /// The prior's ridge over the fit's scaled units ([`crate::laplace::PRIOR_WEIGHT`] × the fit's).
    pub prior_ridge: f64,
}

impl Uncertainty {
    /// The interval of a contrast or advice set by key.
    pub fn get(&self, key: &str) -> Option<&Interval> {
        self.contrasts.iter().chain(&self.k).find(|i| i.key == key)
    }
}

/// Number of reported contrasts: 8 groups, standing, repetition, 4 durations, session length.
pub const N_CONTRASTS: usize = 15;

/// The keys of the reported contrasts, in [`contrast_values`] order.
pub fn contrast_keys() -> Vec<String> {
    let mut keys: Vec<String> = Group::ALL.iter().map(|g| format!("group.{g}")).collect();
    keys.push("standing".into());
    keys.push("repetition".into());
    keys.extend(
        DurationBucket::ALL
            .iter()
            .map(|b| format!("duration.{}", b.as_str())),
    );
    keys.push("session_length".into());
    keys
}

/// The reported contrasts as one vector, in [`contrast_keys`] order.
pub fn contrast_values(c: &Contrasts) -> [f64; N_CONTRASTS] {
    let mut out = [0.0; N_CONTRASTS];
    out[..8].copy_from_slice(&c.group_appeal);
    out[8] = c.standing;
    out[9] = c.repetition;
    out[10..14].copy_from_slice(&c.duration);
    out[14] = c.session_length;
    out
}

/// The contrasts are linear in θ: row c holds the coefficient of every θ_f.
pub(crate) fn contrast_rows() -> Vec<[f64; N_FEATURES]> {
    let mut rows = vec![[0.0; N_FEATURES]; N_CONTRASTS];
    for f in 0..N_FEATURES {
        let mut e = [0.0; N_FEATURES];
        e[f] = 1.0;
        for (row, v) in rows.iter_mut().zip(contrast_values(&Contrasts::of(&e))) {
            row[f] = v;
        }
    }
    rows
}

/// One quantity's standard deviation now and after the expected session (report units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantityChange {
    /// `k.<advice set>` or `group.<group>`.
    pub key: String,
    /// Standard deviation now.
    pub sd_before: f64,
    /// Expected standard deviation after one more session under the advice set.
    pub sd_after: f64,
}

/// What one more session under an advice set is expected to teach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdviceInformation {
    /// The advice set's name.
    pub advice_set: String,
    /// Expected information gain on the quantities (nats): ½·(log det before − log det after)
    /// of their covariance.
    pub information_gain: f64,
    /// The share by which the quantities' geometric-mean standard deviation is expected to
    /// shrink: 1 − exp(−gain / number of quantities).
    pub sd_shrink: f64,
    /// Its own quantities (its k, its target groups' appeal) before and after.
    pub own: Vec<QuantityChange>,
}

/// The advice set to schedule next, with every advice set's figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NextSession {
    /// The quantities judged on (every advice set's k, every targeted group's appeal).
    pub quantities: Vec<String>,
    /// Sessions the model simulated per advice set.
    pub sessions_simulated: usize,
    /// Every advice set, the most informative first.
    pub advice: Vec<AdviceInformation>,
}

impl NextSession {
    /// The most informative advice set.
    pub fn best(&self) -> Option<&AdviceInformation> {
        self.advice.first()
    }
}

/// The standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p = p.clamp(1e-12, 1.0 - 1e-12);
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.024_25 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.024_25 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::dot;

    #[test]
    fn the_normal_quantile_matches_known_values() {
        assert!((normal_quantile(0.95) - 1.644_853_627).abs() < 1e-8);
        assert!((normal_quantile(0.975) - 1.959_963_985).abs() < 1e-8);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        assert!((normal_quantile(0.001) + 3.090_232_306).abs() < 1e-7);
    }

    #[test]
    fn the_contrast_rows_reproduce_the_contrasts() {
        let th: [f64; N_FEATURES] = std::array::from_fn(|i| ((i * 5 % 13) as f64 - 6.0) / 7.0);
        let want = contrast_values(&Contrasts::of(&th));
        for (row, w) in contrast_rows().iter().zip(want) {
            assert!((dot(row, &th) - w).abs() < 1e-12);
        }
        assert_eq!(contrast_keys().len(), N_CONTRASTS);
        assert_eq!(contrast_keys()[4], "group.back");
    }
}
