//! The 54 named features of the `prehab-rsi` v1 session MDP (SPEC §3), their order, the
//! body-part groups, variants and duration buckets, and the block centring used for reports.
use serde::{Deserialize, Serialize};

use crate::error::Error;

/// Number of features φ(s′) of a state reached by an activity.
pub const N_FEATURES: usize = 54;

/// Discount per activity (SPEC §3).
pub const GAMMA: f64 = 0.95;

/// Feature names in SPEC §3 order; reports, exports and the API use exactly these.
#[rustfmt::skip]
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "act.group.neck", "act.group.pecs", "act.group.traps", "act.group.wrists",
    "act.group.back", "act.group.hips", "act.group.hamstrings", "act.group.toes",
    "act.dur.d0", "act.dur.d1", "act.dur.d2", "act.dur.d3",
    "act.standing", "V.standing", "V.non_standing", "V2.standing",
    "V2.non_standing", "VV.standing", "VV.non_standing", "X.neck",
    "X.pecs", "X.traps", "X.wrists", "X.back",
    "X.hips", "X.hamstrings", "X.toes", "X2.neck",
    "X2.pecs", "X2.traps", "X2.wrists", "X2.back",
    "X2.hips", "X2.hamstrings", "X2.toes", "XX.neck",
    "XX.pecs", "XX.traps", "XX.wrists", "XX.back",
    "XX.hips", "XX.hamstrings", "XX.toes", "T.0",
    "T.1", "T.2", "T.3", "T.4",
    "T.5", "T.6", "T.7", "T.8",
    "T.9", "T.10",
];

/// Index of the first `act.group.*` feature.
pub const ACT_GROUP: usize = 0;
/// Index of the first `act.dur.*` feature.
pub const ACT_DUR: usize = 8;
/// Index of `act.standing`.
pub const ACT_STANDING: usize = 12;
/// Index of the first `V.*` feature.
pub const V: usize = 13;
/// Index of the first `V2.*` feature.
pub const V2: usize = 15;
/// Index of the first `VV.*` feature.
pub const VV: usize = 17;
/// Index of the first `X.*` feature.
pub const X: usize = 19;
/// Index of the first `X2.*` feature.
pub const X2: usize = 27;
/// Index of the first `XX.*` feature.
pub const XX: usize = 35;
/// Index of the first `T.*` feature.
pub const T: usize = 43;
/// Number of elapsed-time buckets `T.0` … `T.10`.
pub const N_TIME_BUCKETS: usize = 11;

/// Index of a feature by name, if it is one of [`FEATURE_NAMES`].
pub fn feature_index(name: &str) -> Option<usize> {
    FEATURE_NAMES.iter().position(|n| *n == name)
}

/// A body-part group of the catalogue, in SPEC order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Group {
    /// Neck.
    Neck,
    /// Pectorals.
    Pecs,
    /// Trapezius.
    Traps,
    /// Wrists.
    Wrists,
    /// Back.
    Back,
    /// Hips.
    Hips,
    /// Hamstrings.
    Hamstrings,
    /// Toes.
    Toes,
}

impl Group {
    /// All groups in SPEC order (the order of the `act.group.*`, `X.*`, … features).
    pub const ALL: [Group; 8] = [
        Group::Neck,
        Group::Pecs,
        Group::Traps,
        Group::Wrists,
        Group::Back,
        Group::Hips,
        Group::Hamstrings,
        Group::Toes,
    ];

    /// Position in SPEC order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The wire name, e.g. `neck`.
    pub fn as_str(self) -> &'static str {
        match self {
            Group::Neck => "neck",
            Group::Pecs => "pecs",
            Group::Traps => "traps",
            Group::Wrists => "wrists",
            Group::Back => "back",
            Group::Hips => "hips",
            Group::Hamstrings => "hamstrings",
            Group::Toes => "toes",
        }
    }

    /// Parses a wire name.
    pub fn parse(s: &str) -> Result<Group, Error> {
        Group::ALL
            .into_iter()
            .find(|g| g.as_str() == s)
            .ok_or_else(|| Error::UnknownGroup(s.to_string()))
    }
}

impl std::fmt::Display for Group {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The variant of an exercise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Standing variant.
    Standing,
    /// Seated or lying variant.
    NonStanding,
}

impl Variant {
    /// Both variants in SPEC order.
    pub const ALL: [Variant; 2] = [Variant::Standing, Variant::NonStanding];

    /// Position in SPEC order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The wire name, `standing` or `non_standing`.
    pub fn as_str(self) -> &'static str {
        match self {
            Variant::Standing => "standing",
            Variant::NonStanding => "non_standing",
        }
    }

    /// Parses a wire name.
    pub fn parse(s: &str) -> Result<Variant, Error> {
        Variant::ALL
            .into_iter()
            .find(|v| v.as_str() == s)
            .ok_or_else(|| Error::UnknownVariant(s.to_string()))
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Duration bucket of an activity's measured seconds: d0 [0,60), d1 [60,120), d2 [120,180), d3 [180,∞).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DurationBucket {
    /// [0, 60) s.
    D0,
    /// [60, 120) s.
    D1,
    /// [120, 180) s.
    D2,
    /// 180 s or more.
    D3,
}

impl DurationBucket {
    /// All buckets in order.
    pub const ALL: [DurationBucket; 4] = [
        DurationBucket::D0,
        DurationBucket::D1,
        DurationBucket::D2,
        DurationBucket::D3,
    ];

    /// Position in order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The bucket of a measured duration (negative or NaN seconds fall into d0).
    pub fn from_seconds(seconds: f64) -> DurationBucket {
        if seconds >= 180.0 {
            DurationBucket::D3
        } else if seconds >= 120.0 {
            DurationBucket::D2
        } else if seconds >= 60.0 {
            DurationBucket::D1
        } else {
            DurationBucket::D0
        }
    }

    /// Seconds the planner assumes for an activity of this bucket: 45, 90, 150, 210.
    pub fn representative_seconds(self) -> f64 {
        match self {
            DurationBucket::D0 => 45.0,
            DurationBucket::D1 => 90.0,
            DurationBucket::D2 => 150.0,
            DurationBucket::D3 => 210.0,
        }
    }

    /// Half-open range of measured seconds `[low, high)` (d3's high is infinite).
    pub fn range_seconds(self) -> (f64, f64) {
        match self {
            DurationBucket::D0 => (0.0, 60.0),
            DurationBucket::D1 => (60.0, 120.0),
            DurationBucket::D2 => (120.0, 180.0),
            DurationBucket::D3 => (180.0, f64::INFINITY),
        }
    }

    /// The wire name, `d0` … `d3`.
    pub fn as_str(self) -> &'static str {
        match self {
            DurationBucket::D0 => "d0",
            DurationBucket::D1 => "d1",
            DurationBucket::D2 => "d2",
            DurationBucket::D3 => "d3",
        }
    }
}

/// The elapsed-time bucket `min(floor(elapsed/60), 10)` of the `T.*` features.
pub fn time_bucket(elapsed_s: f64) -> usize {
    if elapsed_s.is_nan() || elapsed_s <= 0.0 {
        0
    } else {
        ((elapsed_s / 60.0).floor() as usize).min(N_TIME_BUCKETS - 1)
    }
}

/// Counts that make up a session state: activities per group (X) and per variant (V), elapsed time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Activities so far per group, SPEC group order.
    pub x: [u16; 8],
    /// Activities so far per variant, SPEC variant order.
    pub v: [u16; 2],
    /// Elapsed seconds (sum of the activities' durations).
    pub elapsed_s: f64,
}

impl Counts {
    /// Number of activities so far.
    pub fn activities(&self) -> usize {
        self.x.iter().map(|&c| c as usize).sum()
    }

    /// The counts after one more activity.
    pub fn after(&self, group: Group, variant: Variant, seconds: f64) -> Counts {
        let mut next = *self;
        next.x[group.index()] = next.x[group.index()].saturating_add(1);
        next.v[variant.index()] = next.v[variant.index()].saturating_add(1);
        next.elapsed_s += seconds;
        next
    }
}

/// φ(s′): the features of the state reached from `before` by an activity of `group`/`variant`
/// lasting `seconds` (whose bucket is `bucket`), added into `out` with weight `weight`.
///
/// It is the sum of three parts that each read one part of the state and of the activity
/// ([`add_phi_group`], [`add_phi_variant`], [`add_phi_duration`]), on disjoint features: the
/// planner computes a continuation's features part by part.
pub fn add_phi(
    before: &Counts,
    group: Group,
    variant: Variant,
    bucket: DurationBucket,
    seconds: f64,
    weight: f64,
    out: &mut [f64; N_FEATURES],
) {
    add_phi_group(&before.x, group, weight, out);
    add_phi_variant(&before.v, variant, weight, out);
    add_phi_duration(before.elapsed_s, bucket, seconds, weight, out);
}

/// The group part of φ(s′) (`act.group`, X, X2, XX): counts per group `x` before the activity.
pub fn add_phi_group(x: &[u16; 8], group: Group, weight: f64, out: &mut [f64; N_FEATURES]) {
    out[ACT_GROUP + group.index()] += weight;
    add_counts(x, group.index(), [X, X2, XX], weight, out);
}

/// The variant part of φ(s′) (`act.standing`, V, V2, VV): counts per variant `v` before it.
pub fn add_phi_variant(v: &[u16; 2], variant: Variant, weight: f64, out: &mut [f64; N_FEATURES]) {
    if variant == Variant::Standing {
        out[ACT_STANDING] += weight;
    }
    add_counts(v, variant.index(), [V, V2, VV], weight, out);
}

/// The count blocks of a part (X, X2, XX or V, V2, VV): for each count, with `now` its value
/// after the activity (one more for `raised`, the one the activity adds to) and `prev` before
/// it, adds `now`, `now²` and `now·prev` at the blocks' offsets.
fn add_counts<const N: usize>(
    before: &[u16; N],
    raised: usize,
    [linear, square, cross]: [usize; 3],
    weight: f64,
    out: &mut [f64; N_FEATURES],
) {
    for (i, &prev) in before.iter().enumerate() {
        let now = if i == raised {
            prev.saturating_add(1)
        } else {
            prev
        };
        let (now, prev) = (now as f64, prev as f64);
        out[linear + i] += weight * now;
        out[square + i] += weight * now * now;
        out[cross + i] += weight * now * prev;
    }
}

/// The duration part of φ(s′) (`act.dur`, T): `elapsed_s` before an activity of `seconds`.
pub fn add_phi_duration(
    elapsed_s: f64,
    bucket: DurationBucket,
    seconds: f64,
    weight: f64,
    out: &mut [f64; N_FEATURES],
) {
    out[ACT_DUR + bucket.index()] += weight;
    out[T + time_bucket(elapsed_s + seconds)] += weight;
}

/// The feature blocks that are one-hot per activity (SPEC §3): a constant moved between them
/// changes no behaviour.
pub const ONE_HOT_BLOCKS: [(usize, usize); 3] = [(ACT_GROUP, 8), (ACT_DUR, 4), (T, N_TIME_BUCKETS)];

/// θ in the reporting convention of SPEC §3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CentredTheta {
    /// θ with each one-hot block (`act.group.*`, `act.dur.*`, `T.*`) centred to mean zero and the
    /// unrevealable direction `V.* = +c, X.* = −c` (Σ V = Σ X) removed.
    pub theta: Vec<f64>,
    /// The sum of the removed one-hot block means: a constant reward per activity. It is the only
    /// behaviour-relevant part that centring takes out (it sets how soon a patient stops), so it
    /// is kept here: `theta` plus this constant on any one block behaves exactly like the raw θ.
    pub per_activity_constant: f64,
}

/// Block-centres θ (see [`CentredTheta`]). `theta` must have [`N_FEATURES`] entries.
pub fn centre(theta: &[f64]) -> CentredTheta {
    let mut out = theta.to_vec();
    let mut constant = 0.0;
    for (start, len) in ONE_HOT_BLOCKS {
        let mean = out[start..start + len].iter().sum::<f64>() / len as f64;
        for w in &mut out[start..start + len] {
            *w -= mean;
        }
        constant += mean;
    }
    // Since Σ_v V_v = Σ_g X_g for every state, θ + c·(1_V − 1_X) behaves like θ. Remove the
    // component of θ along that direction (minimum-norm representative).
    let dot: f64 = out[V..V + 2].iter().sum::<f64>() - out[X..X + 8].iter().sum::<f64>();
    let c = dot / 10.0;
    for w in &mut out[V..V + 2] {
        *w -= c;
    }
    for w in &mut out[X..X + 8] {
        *w += c;
    }
    CentredTheta {
        theta: out,
        per_activity_constant: constant,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_names_follow_the_spec_blocks() {
        assert_eq!(FEATURE_NAMES.len(), 54);
        assert_eq!(FEATURE_NAMES[ACT_GROUP], "act.group.neck");
        assert_eq!(FEATURE_NAMES[ACT_DUR + 3], "act.dur.d3");
        assert_eq!(FEATURE_NAMES[ACT_STANDING], "act.standing");
        assert_eq!(FEATURE_NAMES[V + 1], "V.non_standing");
        assert_eq!(FEATURE_NAMES[VV], "VV.standing");
        assert_eq!(FEATURE_NAMES[X + 7], "X.toes");
        assert_eq!(FEATURE_NAMES[XX + 4], "XX.back");
        assert_eq!(FEATURE_NAMES[T + 10], "T.10");
        let mut sorted = FEATURE_NAMES.to_vec();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 54, "names are unique");
    }

    #[test]
    fn durations_fall_into_half_open_buckets() {
        assert_eq!(DurationBucket::from_seconds(0.0), DurationBucket::D0);
        assert_eq!(DurationBucket::from_seconds(59.9), DurationBucket::D0);
        assert_eq!(DurationBucket::from_seconds(60.0), DurationBucket::D1);
        assert_eq!(DurationBucket::from_seconds(179.99), DurationBucket::D2);
        assert_eq!(DurationBucket::from_seconds(180.0), DurationBucket::D3);
        assert_eq!(DurationBucket::from_seconds(5000.0), DurationBucket::D3);
    }

    #[test]
    fn time_bucket_saturates_at_ten() {
        assert_eq!(time_bucket(0.0), 0);
        assert_eq!(time_bucket(59.0), 0);
        assert_eq!(time_bucket(60.0), 1);
        assert_eq!(time_bucket(599.0), 9);
        assert_eq!(time_bucket(600.0), 10);
        assert_eq!(time_bucket(3600.0), 10);
    }

    #[test]
    fn groups_and_variants_round_trip_through_their_names() {
        for g in Group::ALL {
            assert_eq!(Group::parse(g.as_str()).unwrap(), g);
        }
        for v in Variant::ALL {
            assert_eq!(Variant::parse(v.as_str()).unwrap(), v);
        }
        assert!(Group::parse("elbow").is_err());
    }

    #[test]
    fn phi_of_a_repeated_group_counts_squares_and_products() {
        let s0 = Counts::default();
        let s1 = s0.after(Group::Neck, Variant::Standing, 90.0);
        let mut phi = [0.0; N_FEATURES];
        add_phi(
            &s1,
            Group::Neck,
            Variant::Standing,
            DurationBucket::D1,
            90.0,
            1.0,
            &mut phi,
        );
        assert_eq!(phi[X], 2.0);
        assert_eq!(phi[X2], 4.0);
        assert_eq!(phi[XX], 2.0);
        assert_eq!(phi[V], 2.0);
        assert_eq!(phi[VV], 2.0);
        assert_eq!(phi[T + 3], 1.0);
        assert_eq!(phi[ACT_STANDING], 1.0);
    }

    #[test]
    fn centring_keeps_behaviour_relevant_constant() {
        let mut theta = vec![0.0; N_FEATURES];
        theta[ACT_GROUP] = 8.0;
        theta[T + 2] = 11.0;
        let c = centre(&theta);
        assert!((c.theta[ACT_GROUP..ACT_GROUP + 8].iter().sum::<f64>()).abs() < 1e-12);
        assert!((c.per_activity_constant - 2.0).abs() < 1e-12);
        assert!((c.theta[ACT_GROUP] - 7.0).abs() < 1e-12);
    }
}
