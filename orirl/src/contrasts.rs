//! Behavioural contrasts of θ: differences the patient's choices can reveal, in reward units,
//! computed from the feature layout of SPEC §3 (what reports state in words).
//!
//! Raw θ entries mislead: several features move together (the first time a group is done,
//! `act.group.g`, `X.g` and `X2.g` are all 1), and a constant shifted between one-hot blocks
//! changes nothing. So each contrast is the reward difference of two choices:
//! - group appeal: the reward of doing a group for the first time, centred over groups;
//! - standing: a first standing activity minus a first seated or lying one;
//! - repetition: the extra reward of doing a group a second time rather than the first, averaged
//!   over groups;
//! - duration: the duration-bucket weights, centred over buckets;
//! - session length: the late elapsed-time buckets (`T.5` … `T.10`, five minutes or more)
//!   against the early ones (`T.0` … `T.4`).
use serde::{Deserialize, Serialize};

use crate::features::{
    ACT_DUR, ACT_GROUP, ACT_STANDING, DurationBucket, Group, N_FEATURES, N_TIME_BUCKETS, T, V, V2,
    Variant, X, X2, XX,
};

/// First elapsed-time bucket that counts as late in [`Contrasts::session_length`] (5 minutes).
pub const LATE_TIME_BUCKET: usize = 5;

/// The contrasts of one θ (SPEC order, [`N_FEATURES`] entries).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Contrasts {
    /// First-time appeal of each group minus the mean over groups, in [`Group::ALL`] order.
    pub group_appeal: [f64; 8],
    /// First standing activity minus first seated or lying one (positive: prefers standing).
    pub standing: f64,
    /// Mean over groups of the second time's reward minus the first time's (negative: seeks
    /// variety).
    pub repetition: f64,
    /// Each duration bucket's weight minus the mean over buckets, in [`DurationBucket::ALL`]
    /// order.
    pub duration: [f64; 4],
    /// Mean of the late time buckets minus the mean of the early ones (negative: prefers short
    /// sessions).
    pub session_length: f64,
}

/// The reward of doing `g` for the first time in a session: `act.group.g` + `X.g` + `X2.g`
/// (X = 1, X2 = 1, XX = 1·0).
pub fn first_time(theta: &[f64; N_FEATURES], g: Group) -> f64 {
    let i = g.index();
    theta[ACT_GROUP + i] + theta[X + i] + theta[X2 + i]
}

/// The reward of doing `g` for the second time: X = 2, X2 = 4, XX = 2·1.
pub fn second_time(theta: &[f64; N_FEATURES], g: Group) -> f64 {
    let i = g.index();
    theta[ACT_GROUP + i] + 2.0 * theta[X + i] + 4.0 * theta[X2 + i] + 2.0 * theta[XX + i]
}

/// A first activity of variant `v`: `V.v` + `V2.v`, plus `act.standing` when standing.
fn first_of_variant(theta: &[f64; N_FEATURES], v: Variant) -> [f64; 3] {
    let i = v.index();
    let act = if v == Variant::Standing {
        theta[ACT_STANDING]
    } else {
        0.0
    };
    [act, theta[V + i], theta[V2 + i]]
}

impl Contrasts {
    /// The contrasts of θ.
    pub fn of(theta: &[f64; N_FEATURES]) -> Contrasts {
        let appeal: Vec<f64> = Group::ALL.iter().map(|&g| first_time(theta, g)).collect();
        let mean_appeal = appeal.iter().sum::<f64>() / Group::ALL.len() as f64;
        let group_appeal = std::array::from_fn(|i| appeal[i] - mean_appeal);
        let [act, v_st, v2_st] = first_of_variant(theta, Variant::Standing);
        let [_, v_ns, v2_ns] = first_of_variant(theta, Variant::NonStanding);
        let standing = act + v_st + v2_st - v_ns - v2_ns;
        let repetition = Group::ALL
            .iter()
            .map(|&g| second_time(theta, g) - first_time(theta, g))
            .sum::<f64>()
            / Group::ALL.len() as f64;
        let dur: Vec<f64> = DurationBucket::ALL
            .iter()
            .map(|b| theta[ACT_DUR + b.index()])
            .collect();
        let mean_dur = dur.iter().sum::<f64>() / dur.len() as f64;
        let duration = std::array::from_fn(|i| dur[i] - mean_dur);
        let t = |i: usize| theta[T + i];
        let late_n = (N_TIME_BUCKETS - LATE_TIME_BUCKET) as f64;
        let session_length = (LATE_TIME_BUCKET..N_TIME_BUCKETS).map(t).sum::<f64>() / late_n
            - (0..LATE_TIME_BUCKET).map(t).sum::<f64>() / LATE_TIME_BUCKET as f64;
        Contrasts {
            group_appeal,
            standing,
            repetition,
            duration,
            session_length,
        }
    }

    /// The appeal contrast of one group.
    pub fn appeal(&self, g: Group) -> f64 {
        self.group_appeal[g.index()]
    }

    /// The contrast of one duration bucket.
    pub fn duration_of(&self, b: DurationBucket) -> f64 {
        self.duration[b.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{Counts, add_phi, feature_index};

    fn theta(entries: &[(&str, f64)]) -> [f64; N_FEATURES] {
        let mut th = [0.0; N_FEATURES];
        for (n, v) in entries {
            th[feature_index(n).unwrap()] = *v;
        }
        th
    }

    fn dot(a: &[f64; N_FEATURES], b: &[f64; N_FEATURES]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// w·φ of one activity from state `s` (at 90 s, bucket d1).
    fn reward(th: &[f64; N_FEATURES], s: &Counts, g: Group, v: Variant) -> f64 {
        let mut phi = [0.0; N_FEATURES];
        add_phi(s, g, v, DurationBucket::D1, 90.0, 1.0, &mut phi);
        dot(th, &phi)
    }

    #[test]
    fn first_and_second_time_are_the_rewards_of_those_activities_minus_shared_terms() {
        let th: [f64; N_FEATURES] = std::array::from_fn(|i| ((i * 7 % 11) as f64 - 5.0) / 10.0);
        let s0 = Counts::default();
        for g in Group::ALL {
            let s1 = s0.after(g, Variant::Standing, 90.0);
            // Same variant, bucket and time bucket both times except the counts of g and of V.
            let d_actual =
                reward(&th, &s1, g, Variant::Standing) - reward(&th, &s0, g, Variant::Standing);
            let d_variant =
                (2.0 - 1.0) * th[V] + (4.0 - 1.0) * th[V2] + 2.0 * th[crate::features::VV];
            let d_time = th[T + 3] - th[T + 1];
            let want = second_time(&th, g) - first_time(&th, g);
            assert!((d_actual - d_variant - d_time - want).abs() < 1e-12, "{g}");
        }
    }

    #[test]
    fn a_liked_group_has_positive_appeal_and_the_appeals_sum_to_zero() {
        let c = Contrasts::of(&theta(&[("act.group.back", 1.2), ("X.wrists", -0.8)]));
        assert!((c.appeal(Group::Back) - (1.2 + 0.8 / 8.0 - 1.2 / 8.0)).abs() < 1e-12);
        assert!(c.appeal(Group::Wrists) < 0.0);
        assert!(c.group_appeal.iter().sum::<f64>().abs() < 1e-12);
    }

    #[test]
    fn a_constant_on_every_group_changes_no_appeal() {
        let base = theta(&[("act.group.neck", -0.5), ("X2.hips", 0.3)]);
        let mut shifted = base;
        for g in Group::ALL {
            shifted[X + g.index()] += 3.0;
        }
        let (a, b) = (Contrasts::of(&base), Contrasts::of(&shifted));
        for g in Group::ALL {
            assert!((a.appeal(g) - b.appeal(g)).abs() < 1e-12);
        }
    }

    #[test]
    fn standing_compares_first_standing_with_first_seated() {
        let c = Contrasts::of(&theta(&[
            ("act.standing", 0.6),
            ("V.non_standing", 0.2),
            ("V2.standing", 0.1),
        ]));
        assert!((c.standing - (0.6 + 0.1 - 0.2)).abs() < 1e-12);
        let s0 = Counts::default();
        let th = theta(&[
            ("act.standing", 0.6),
            ("V.non_standing", 0.2),
            ("V2.standing", 0.1),
        ]);
        let want = reward(&th, &s0, Group::Neck, Variant::Standing)
            - reward(&th, &s0, Group::Neck, Variant::NonStanding);
        assert!((c.standing - want).abs() < 1e-12);
    }

    #[test]
    fn wearing_out_on_every_group_reads_as_negative_repetition() {
        let mut th = [0.0; N_FEATURES];
        for g in Group::ALL {
            th[XX + g.index()] = -0.5;
        }
        assert!((Contrasts::of(&th).repetition + 1.0).abs() < 1e-12);
    }

    #[test]
    fn durations_are_centred_and_late_buckets_are_from_five_minutes() {
        let c = Contrasts::of(&theta(&[("act.dur.d3", 0.8), ("T.5", -0.6), ("T.4", 0.5)]));
        assert!((c.duration_of(DurationBucket::D3) - 0.6).abs() < 1e-12);
        assert!((c.duration_of(DurationBucket::D0) + 0.2).abs() < 1e-12);
        assert!((c.session_length - (-0.6 / 6.0 - 0.5 / 5.0)).abs() < 1e-12);
    }
}
