//! Option ranking for the robot: every option's score in the current session state (the Q* of
//! its best duration under ω = θ + k·R), best first, with its largest contributions in words.
//! A [`Ranker`] keeps its planner tables between calls, so re-ranking during a session costs
//! microseconds; a [`RankerCache`] keeps the rankers of its last few models (a new model costs
//! one planner build, a few milliseconds). The cache is a value its owner keeps (the server holds
//! one for its plans and rank requests); the crate holds no state of its own. The free function
//! [`rank`] is the one-off form: a fresh ranker per call.
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{
    ACT_GROUP, ACT_STANDING, Counts, DurationBucket, N_FEATURES, Variant, X, X2, XX,
};
use crate::planner::{Planner, PlannerOptions};
use crate::task::{Task, omega};
use crate::trajectory::SessionSoFar;

/// A session state a ranking can be asked for.
pub trait SessionStateLike {
    /// The state's counts (validating option ids against the catalogue).
    fn counts(&self, catalogue: &Catalogue) -> Result<Counts>;
}

impl SessionStateLike for Counts {
    fn counts(&self, _: &Catalogue) -> Result<Counts> {
        Ok(*self)
    }
}

impl SessionStateLike for SessionSoFar {
    fn counts(&self, catalogue: &Catalogue) -> Result<Counts> {
        Counts::from_session_so_far(self, catalogue)
    }
}

/// One ranked option.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ranked {
    /// Option id.
    pub option: String,
    /// Q* of its best duration.
    pub score: f64,
    /// That duration.
    pub best_bucket: DurationBucket,
    /// Largest contributions in words, largest first.
    pub reasons: Vec<String>,
}

/// Ranks options for one task and model; reuse it for every state of a session.
pub struct Ranker {
    catalogue: Catalogue,
    task: Task,
    theta: [f64; N_FEATURES],
    k: f64,
    planner: Planner,
}

impl Ranker {
    /// A ranker for `task` under θ (SPEC order, [`N_FEATURES`] entries) and k.
    pub fn new(
        catalogue: &Catalogue,
        task: &Task,
        theta: &[f64],
        k: f64,
        opts: PlannerOptions,
    ) -> Result<Ranker> {
        task.validate()?;
        if theta.len() != N_FEATURES || theta.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "theta",
                format!("needs {N_FEATURES} finite weights"),
            ));
        }
        if !k.is_finite() {
            return Err(Error::invalid("k", "must be finite"));
        }
        let w = omega(theta, k, task);
        let planner = Planner::new(catalogue, task.session_length_s, &w, opts)?;
        let mut th = [0.0; N_FEATURES];
        th.copy_from_slice(theta);
        Ok(Ranker {
            catalogue: catalogue.clone(),
            task: task.clone(),
            theta: th,
            k,
            planner,
        })
    }

    /// Every option in `state`, best first.
    pub fn rank(&mut self, state: &impl SessionStateLike) -> Result<Vec<Ranked>> {
        let s = state.counts(&self.catalogue)?;
        let q = self.planner.q_table(&s);
        let groups = self.catalogue.groups();
        let mean_group = groups
            .iter()
            .map(|g| self.theta[ACT_GROUP + g.index()])
            .sum::<f64>()
            / groups.len().max(1) as f64;
        let mut out: Vec<(usize, Ranked)> = self
            .catalogue
            .options()
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (mut best, mut bucket) = (f64::NEG_INFINITY, DurationBucket::D0);
                for b in DurationBucket::ALL {
                    let v = q.get(o.group, o.variant, b);
                    if v > best {
                        best = v;
                        bucket = b;
                    }
                }
                let reasons = self.reasons(&s, o.group, o.variant, mean_group);
                (
                    i,
                    Ranked {
                        option: o.id.clone(),
                        score: best,
                        best_bucket: bucket,
                        reasons,
                    },
                )
            })
            .collect();
        out.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
        Ok(out.into_iter().map(|(_, r)| r).collect())
    }

    fn reasons(
        &self,
        s: &Counts,
        g: crate::features::Group,
        v: Variant,
        mean_group: f64,
    ) -> Vec<String> {
        let th = &self.theta;
        let mut items: Vec<(f64, String)> = Vec::new();
        let pref = th[ACT_GROUP + g.index()] - mean_group;
        if pref > 0.0 {
            items.push((pref, format!("likes {} exercises ({pref:+.1})", g.as_str())));
        } else {
            items.push((
                pref,
                format!("dislikes {} exercises ({pref:+.1})", g.as_str()),
            ));
        }
        // Each reason is true of this option on its own: a seated option for a patient who
        // prefers standing says it is seated against that preference, never "prefers standing".
        let st = th[ACT_STANDING];
        items.push(match (v, st >= 0.0) {
            (Variant::Standing, true) => (st, format!("prefers standing ({st:+.1})")),
            (Variant::Standing, false) => (
                st,
                format!("standing, though the patient usually prefers sitting or lying ({st:+.1})"),
            ),
            (Variant::NonStanding, true) => (
                -st,
                format!(
                    "seated or lying, though the patient usually prefers standing ({:+.1})",
                    -st
                ),
            ),
            (Variant::NonStanding, false) => {
                (-st, format!("prefers sitting or lying ({:+.1})", -st))
            }
        });
        let x = s.x[g.index()] as f64;
        if x >= 1.0 {
            let (a, b, c) = (th[X + g.index()], th[X2 + g.index()], th[XX + g.index()]);
            let sfn = |n: f64| a * n + (b + c) * n * n;
            let rep = sfn(x + 1.0) - sfn(x) - c * (x + 1.0);
            let times = match s.x[g.index()] {
                1 => "once".to_string(),
                2 => "twice".to_string(),
                n => format!("{n} times"),
            };
            let mood = if rep < 0.0 {
                "may want a change"
            } else {
                "likes to keep going"
            };
            items.push((
                rep,
                format!("just did {} {times}, {mood} ({rep:+.1})", g.as_str()),
            ));
        }
        items.retain(|(v, _)| v.abs() >= 0.05);
        items.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
        let mut out: Vec<String> = Vec::new();
        if self.task.targets(g) {
            // Below 0.05 the number reads +0.0: that is little motivation, not a push.
            out.push(if self.k >= 0.05 {
                format!("advised today ({:+.1})", self.k)
            } else {
                format!("advised today, but little motivation ({:+.1})", self.k)
            });
        }
        out.extend(items.into_iter().take(3).map(|(_, s)| s));
        out
    }
}

/// Rankers a [`RankerCache::default`] keeps: its most recent (catalogue, task, θ, k).
pub const DEFAULT_RANKER_CACHE: usize = 8;

type CachedRanker = Arc<Mutex<Ranker>>;

/// A cache entry: the inputs (θ and k as bits) and the ranker, which ranks under its own lock.
struct CacheEntry {
    catalogue: Catalogue,
    task: Task,
    theta: Vec<u64>,
    k: u64,
    ranker: CachedRanker,
}

impl CacheEntry {
    fn is_for(&self, catalogue: &Catalogue, task: &Task, theta: &[f64], k: f64) -> bool {
        self.k == k.to_bits()
            && self.theta.len() == theta.len()
            && self.theta.iter().zip(theta).all(|(a, b)| *a == b.to_bits())
            && self.task == *task
            && self.catalogue == *catalogue
    }
}

/// The [`Ranker`]s of the last few (catalogue, task, θ, k), most recent last, so that repeated
/// rankings for the same model reuse its planner tables; the answer is the same as a fresh
/// [`Ranker`]'s. Shared by reference between threads (it locks inside; a ranker ranks under its
/// own lock, and a new one is built outside the cache's lock).
pub struct RankerCache {
    capacity: usize,
    entries: Mutex<Vec<CacheEntry>>,
}

impl Default for RankerCache {
    /// A cache of [`DEFAULT_RANKER_CACHE`] rankers.
    fn default() -> Self {
        RankerCache::new(DEFAULT_RANKER_CACHE)
    }
}

impl RankerCache {
    /// An empty cache keeping up to `capacity` rankers (at least one). `const`, so that an owner
    /// may keep it in a `static`.
    pub const fn new(capacity: usize) -> RankerCache {
        RankerCache {
            capacity: if capacity == 0 { 1 } else { capacity },
            entries: Mutex::new(Vec::new()),
        }
    }

    /// The cached ranker for these inputs, or a new one.
    fn ranker(
        &self,
        catalogue: &Catalogue,
        task: &Task,
        theta: &[f64],
        k: f64,
    ) -> Result<CachedRanker> {
        let lock = || self.entries.lock().unwrap_or_else(|e| e.into_inner());
        {
            let mut cache = lock();
            if let Some(i) = cache
                .iter()
                .position(|e| e.is_for(catalogue, task, theta, k))
            {
                let e = cache.remove(i);
                let r = e.ranker.clone();
                cache.push(e);
                return Ok(r);
            }
        }
        let ranker = Arc::new(Mutex::new(Ranker::new(
            catalogue,
            task,
            theta,
            k,
            PlannerOptions::default(),
        )?));
        let mut cache = lock();
        if cache.len() >= self.capacity {
            cache.remove(0);
        }
        cache.push(CacheEntry {
            catalogue: catalogue.clone(),
            task: task.clone(),
            theta: theta.iter().map(|v| v.to_bits()).collect(),
            k: k.to_bits(),
            ranker: ranker.clone(),
        });
        Ok(ranker)
    }

    /// Ranks every option for `task` under θ and k in `state`, best first, with the cached
    /// ranker of this model (built with the default [`PlannerOptions`] on first use).
    pub fn rank(
        &self,
        catalogue: &Catalogue,
        task: &Task,
        theta: &[f64],
        k: f64,
        state: &impl SessionStateLike,
    ) -> Result<Vec<Ranked>> {
        let r = self.ranker(catalogue, task, theta, k)?;
        let mut r = r.lock().unwrap_or_else(|e| e.into_inner());
        r.rank(state)
    }
}

/// Ranks every option for `task` under θ and k in `state`, best first, with a fresh [`Ranker`]
/// (default [`PlannerOptions`]). To rank the same model again, keep the [`Ranker`] or use a
/// [`RankerCache`].
pub fn rank(
    catalogue: &Catalogue,
    task: &Task,
    theta: &[f64],
    k: f64,
    state: &impl SessionStateLike,
) -> Result<Vec<Ranked>> {
    Ranker::new(catalogue, task, theta, k, PlannerOptions::default())?.rank(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::Group;
    use crate::trajectory::Activity;

    #[test]
    fn liked_standing_group_ranks_first_with_reasons() {
        let cat = Catalogue::prehab_rsi();
        let task = Task::prehab_tasks(600.0).remove(0);
        let mut th = [0.0; N_FEATURES];
        th[ACT_GROUP + Group::Back.index()] = 1.0;
        th[ACT_GROUP + Group::Wrists.index()] = -1.0;
        th[ACT_STANDING] = 0.8;
        th[crate::features::T] = 0.5;
        let r = rank(&cat, &task, &th, 0.2, &Counts::default()).unwrap();
        assert_eq!(r.len(), 16);
        assert_eq!(r[0].option, "back.standing");
        assert!(
            r[0].reasons
                .iter()
                .any(|s| s.starts_with("prefers standing (+0.8)")),
            "{:?}",
            r[0].reasons
        );
        let pos = |id: &str| r.iter().position(|x| x.option == id).unwrap();
        assert!(pos("back.standing") < pos("wrists.standing"));
        assert!(
            r.iter()
                .find(|x| x.option == "neck.standing")
                .unwrap()
                .reasons[0]
                .starts_with("advised today")
        );
        assert!(r.windows(2).all(|w| w[0].score >= w[1].score));
    }

    /// The number in a reason's parentheses.
    fn number(reason: &str) -> f64 {
        let inner = reason.rsplit('(').next().unwrap().trim_end_matches(')');
        inner
            .parse()
            .unwrap_or_else(|_| panic!("no number in {reason:?}"))
    }

    #[test]
    fn a_seated_option_never_says_prefers_standing() {
        let cat = Catalogue::prehab_rsi();
        let task = Task::prehab_tasks(600.0).remove(0);
        let mut th = [0.0; N_FEATURES];
        th[ACT_STANDING] = 0.5;
        let r = rank(&cat, &task, &th, 1.0, &Counts::default()).unwrap();
        let toes = r.iter().find(|x| x.option == "toes.non_standing").unwrap();
        assert!(
            toes.reasons.contains(
                &"seated or lying, though the patient usually prefers standing (-0.5)".to_string()
            ),
            "{:?}",
            toes.reasons
        );
        let standing = r.iter().find(|x| x.option == "toes.standing").unwrap();
        assert!(
            standing
                .reasons
                .contains(&"prefers standing (+0.5)".to_string())
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// Every reason reads true of its option alone: what it says matches the option's
        /// group and variant, and its sign matches its words.
        #[test]
        fn every_reason_is_true_of_its_option(
            groups in proptest::collection::vec(-2.0f64..2.0, 8),
            standing in -2.0f64..2.0,
            repeat in -1.0f64..1.0,
            k in -1.0f64..2.0,
            done in proptest::sample::select(vec!["neck.standing", "toes.non_standing", "wrists.standing"]),
        ) {
            let cat = Catalogue::prehab_rsi();
            let task = Task::prehab_tasks(600.0).remove(0);
            let mut th = [0.0; N_FEATURES];
            for (i, w) in groups.iter().enumerate() {
                th[ACT_GROUP + i] = *w;
            }
            th[ACT_STANDING] = standing;
            for i in 0..8 {
                th[X2 + i] = repeat;
            }
            let state = SessionSoFar { activities: vec![Activity::new(done, 60.0)] };
            for o in rank(&cat, &task, &th, k, &state).unwrap() {
                let (group, variant) = o.option.split_once('.').unwrap();
                for why in &o.reasons {
                    let n = number(why);
                    let says = |p: &str| why.starts_with(p);
                    if says("prefers standing") {
                        proptest::prop_assert!(variant == "standing" && n > 0.0, "{} {why}", o.option);
                    } else if says("prefers sitting or lying") {
                        proptest::prop_assert!(variant == "non_standing" && n > 0.0, "{} {why}", o.option);
                    } else if says("seated or lying, though") {
                        proptest::prop_assert!(variant == "non_standing" && n < 0.0, "{} {why}", o.option);
                    } else if says("standing, though") {
                        proptest::prop_assert!(variant == "standing" && n < 0.0, "{} {why}", o.option);
                    } else if says("likes ") {
                        proptest::prop_assert!(why.contains(group) && n > 0.0, "{} {why}", o.option);
                    } else if says("dislikes ") {
                        proptest::prop_assert!(why.contains(group) && n < 0.0, "{} {why}", o.option);
                    } else if says("just did") {
                        proptest::prop_assert!(why.contains(group), "{} {why}", o.option);
                        proptest::prop_assert_eq!(why.contains("may want a change"), n < 0.0, "{}", why);
                    } else if says("advised today") {
                        proptest::prop_assert!(task.targets(crate::features::Group::parse(group).unwrap()));
                        proptest::prop_assert_eq!(why.contains("little motivation"), n <= 0.0, "{}", why);
                    } else {
                        proptest::prop_assert!(false, "unknown reason {why:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn repetition_is_named_in_words() {
        let cat = Catalogue::prehab_rsi();
        let task = Task::prehab_tasks(600.0).remove(0);
        let mut th = [0.0; N_FEATURES];
        th[X2] = -0.5;
        let state = SessionSoFar {
            activities: vec![
                Activity::new("neck.standing", 60.0),
                Activity::new("neck.non_standing", 60.0),
            ],
        };
        let r = rank(&cat, &task, &th, 1.0, &state).unwrap();
        let neck = r.iter().find(|x| x.option == "neck.standing").unwrap();
        assert!(
            neck.reasons
                .iter()
                .any(|s| s.starts_with("just did neck twice")),
            "{:?}",
            neck.reasons
        );
    }

    #[test]
    fn cached_rank_matches_a_fresh_ranker() {
        let cat = Catalogue::prehab_rsi();
        let tasks = Task::prehab_tasks(600.0);
        let mut th = [0.0; N_FEATURES];
        th[ACT_GROUP + Group::Hips.index()] = 0.7;
        th[X2 + Group::Hips.index()] = -0.4;
        let mid = Counts::default()
            .after(Group::Hips, Variant::Standing, 95.0)
            .after(Group::Neck, Variant::NonStanding, 70.0);
        let cache = RankerCache::default();
        // More models than the cache holds, each asked twice and mid-session.
        for round in 0..2 {
            for i in 0..DEFAULT_RANKER_CACHE + 2 {
                let task = &tasks[i % tasks.len()];
                let k = 0.5 + i as f64;
                for s in [Counts::default(), mid] {
                    let cached = cache.rank(&cat, task, &th, k, &s).unwrap();
                    let fresh = Ranker::new(&cat, task, &th, k, PlannerOptions::default())
                        .unwrap()
                        .rank(&s)
                        .unwrap();
                    assert_eq!(cached, fresh, "round {round}, model {i}");
                }
            }
        }
        // A different θ is a different model.
        th[ACT_STANDING] = 2.0;
        let a = cache
            .rank(&cat, &tasks[0], &th, 0.5, &Counts::default())
            .unwrap();
        let b = Ranker::new(&cat, &tasks[0], &th, 0.5, PlannerOptions::default())
            .unwrap()
            .rank(&Counts::default())
            .unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn unknown_option_in_state_is_an_error() {
        let cat = Catalogue::prehab_rsi();
        let task = Task::prehab_tasks(600.0).remove(0);
        let state = SessionSoFar {
            activities: vec![Activity::new("x", 1.0)],
        };
        assert_eq!(
            rank(&cat, &task, &[0.0; N_FEATURES], 1.0, &state).unwrap_err(),
            Error::UnknownOption("x".into())
        );
        assert!(rank(&cat, &task, &[0.0; 3], 1.0, &Counts::default()).is_err());
    }
}
