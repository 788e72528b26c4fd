//! Simulated patients with interpretable hidden traits, choosing Boltzmann-rationally under
//! ω_i = θ + k_i·R_i with the exact planner: P(a|s) ∝ exp(α·Q*(s,a)). Seeded (ChaCha8), so a
//! patient with the same traits and seed makes the same sessions. Used by the tests, the demo
//! data and the robot agent's simulated mode (through the step API [`SimulatedPatient::choose`]).
//! A whole session comes back as the engine's own [`SimulatedSession`]; ids, times and robot
//! events of a wire log are made of it outside this crate (`protocol::engine::session_log`).
use std::collections::{BTreeMap, HashMap};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{
    ACT_DUR, ACT_GROUP, ACT_STANDING, Counts, DurationBucket, Group, N_FEATURES, T, X2, XX,
};
use crate::planner::{Planner, PlannerOptions, QTable};
use crate::task::{MAX_SESSION_S, MIN_SESSION_S, Task, omega};
use crate::trajectory::{Activity, End, SessionRecord, SessionSoFar};

/// Break prompt time assumed by [`SimulatedPatient::run_session`] (SPEC default), seconds.
pub const DEFAULT_BREAK_S: f64 = 300.0;

/// Hidden traits of a simulated patient. Every field has a default, so a JSON file need only
/// name the traits that differ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Traits {
    /// A label for reports.
    pub name: String,
    /// Groups the patient enjoys (+`like_strength` on `act.group.<g>`).
    pub liked_groups: Vec<Group>,
    /// Groups the patient avoids (−`like_strength`).
    pub disliked_groups: Vec<Group>,
    /// Size of likes and dislikes.
    pub like_strength: f64,
    /// Weight on `act.standing`: positive loves standing, negative prefers sitting or lying.
    pub standing_preference: f64,
    /// 0 … 2: how much repeating a group in a session bores the patient (on X2 and XX).
    pub variety_seeking: f64,
    /// Session length the patient is comfortable with, seconds; beyond it each activity costs.
    pub preferred_session_s: f64,
    /// The activity duration the patient likes.
    pub preferred_duration: DurationBucket,
    /// Weight on the preferred duration bucket.
    pub duration_strength: f64,
    /// Reward per activity while within the preferred session length.
    pub enjoyment: f64,
    /// Motivation k per advice set name; unnamed sets get `default_motivation`.
    pub motivation: BTreeMap<String, f64>,
    /// k for advice sets not in `motivation`.
    pub default_motivation: f64,
    /// Boltzmann rationality α: higher is more consistent.
    pub rationality: f64,
}

impl Default for Traits {
    fn default() -> Self {
        Traits {
            name: "average".into(),
            liked_groups: vec![],
            disliked_groups: vec![],
            like_strength: 1.0,
            standing_preference: 0.0,
            variety_seeking: 0.3,
            preferred_session_s: 480.0,
            preferred_duration: DurationBucket::D1,
            duration_strength: 0.5,
            enjoyment: 0.6,
            motivation: BTreeMap::new(),
            default_motivation: 1.0,
            rationality: 3.0,
        }
    }
}

impl Traits {
    /// Names accepted by [`Traits::preset`].
    pub const PRESETS: [&'static str; 7] = [
        "back_lover",
        "wrist_avoider",
        "variety_seeker",
        "short_sessions",
        "neck_fan",
        "average",
        "short_activities",
    ];

    /// A named preset: `back_lover` (loves back exercises and standing, dislikes wrists),
    /// `wrist_avoider`, `variety_seeker`, `short_sessions`, `neck_fan`, `average`,
    /// `short_activities` (a back lover who does many 45 s activities and fills the whole
    /// session: about 13 choices a 600 s session, so 40 sessions, a month of twice-daily
    /// sessions, are ~520 choices; the benchmarks' and `scripts/bench-jobs.sh`'s patient).
    pub fn preset(name: &str) -> Result<Traits> {
        use Group::*;
        let base = Traits {
            name: name.to_string(),
            ..Traits::default()
        };
        Ok(match name {
            "back_lover" => Traits {
                liked_groups: vec![Back],
                disliked_groups: vec![Wrists],
                like_strength: 1.2,
                standing_preference: 0.8,
                ..base
            },
            "wrist_avoider" => Traits {
                disliked_groups: vec![Wrists, Toes],
                like_strength: 1.5,
                motivation: [("wrist_tension".to_string(), 0.3)].into_iter().collect(),
                ..base
            },
            "variety_seeker" => Traits {
                variety_seeking: 1.2,
                standing_preference: -0.4,
                preferred_duration: DurationBucket::D0,
                ..base
            },
            "short_sessions" => Traits {
                preferred_session_s: 240.0,
                preferred_duration: DurationBucket::D0,
                duration_strength: 0.8,
                liked_groups: vec![Hips],
                ..base
            },
            "neck_fan" => Traits {
                liked_groups: vec![Neck, Traps],
                disliked_groups: vec![Hamstrings],
                standing_preference: -0.7,
                preferred_duration: DurationBucket::D2,
                ..base
            },
            "average" => base,
            "short_activities" => Traits {
                liked_groups: vec![Back],
                disliked_groups: vec![Wrists],
                like_strength: 1.2,
                standing_preference: 0.8,
                preferred_duration: DurationBucket::D0,
                duration_strength: 2.0,
                enjoyment: 1.5,
                preferred_session_s: 700.0,
                ..base
            },
            other => {
                return Err(Error::invalid(
                    "traits.preset",
                    format!("unknown preset `{other}`"),
                ));
            }
        })
    }

    /// Checks the numbers are finite and in range.
    pub fn validate(&self) -> Result<()> {
        let nums = [
            ("like_strength", self.like_strength),
            ("standing_preference", self.standing_preference),
            ("variety_seeking", self.variety_seeking),
            ("preferred_session_s", self.preferred_session_s),
            ("duration_strength", self.duration_strength),
            ("enjoyment", self.enjoyment),
            ("default_motivation", self.default_motivation),
            ("rationality", self.rationality),
        ];
        for (f, v) in nums {
            if !v.is_finite() {
                return Err(Error::invalid(&format!("traits.{f}"), "must be finite"));
            }
        }
        if self.rationality <= 0.0 {
            return Err(Error::invalid("traits.rationality", "must be positive"));
        }
        if self.motivation.values().any(|k| !k.is_finite()) {
            return Err(Error::invalid("traits.motivation", "must be finite"));
        }
        Ok(())
    }

    /// The true θ these traits imply (SPEC feature order).
    pub fn theta(&self) -> [f64; N_FEATURES] {
        let mut th = [0.0; N_FEATURES];
        for g in &self.liked_groups {
            th[ACT_GROUP + g.index()] += self.like_strength;
        }
        for g in &self.disliked_groups {
            th[ACT_GROUP + g.index()] -= self.like_strength;
        }
        th[ACT_STANDING] = self.standing_preference;
        for g in 0..8 {
            th[X2 + g] = -0.3 * self.variety_seeking;
            th[XX + g] = -0.3 * self.variety_seeking;
        }
        th[ACT_DUR + self.preferred_duration.index()] += self.duration_strength;
        for b in 0..11 {
            let start = 60.0 * b as f64;
            th[T + b] = if start < self.preferred_session_s {
                self.enjoyment
            } else {
                -1.5
            };
        }
        th
    }

    /// True k for an advice set.
    pub fn k(&self, task: &str) -> f64 {
        self.motivation
            .get(task)
            .copied()
            .unwrap_or(self.default_motivation)
    }
}

/// What a simulated patient does next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Choice {
    /// Do an option for a measured number of seconds.
    Activity {
        /// Option id.
        option: String,
        /// Measured seconds.
        duration_s: f64,
    },
    /// End the session.
    Stop,
}

/// One whole session of a simulated patient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulatedSession {
    /// The activities (option ids and measured seconds) and how the session ended: the patient
    /// stopped, or elapsed reached the session length.
    pub record: SessionRecord,
    /// Index of the activity after which the robot prompted a break: the first that brought
    /// elapsed to [`DEFAULT_BREAK_S`] while the session was still running.
    pub break_after: Option<usize>,
    /// 128 bits drawn from the patient's generator after the session, for a session id.
    pub id: u128,
}

/// A seeded simulated patient.
pub struct SimulatedPatient {
    traits: Traits,
    catalogue: Catalogue,
    rng: ChaCha8Rng,
    planners: HashMap<(String, u64), Planner>,
}

impl SimulatedPatient {
    /// A patient with `traits` choosing from `catalogue`, seeded with `seed`.
    pub fn new(traits: Traits, catalogue: Catalogue, seed: u64) -> Result<SimulatedPatient> {
        traits.validate()?;
        if !catalogue.is_product() {
            return Err(Error::invalid(
                "catalogue",
                "every group must offer every variant the catalogue has",
            ));
        }
        Ok(SimulatedPatient {
            traits,
            catalogue,
            rng: ChaCha8Rng::seed_from_u64(seed),
            planners: HashMap::new(),
        })
    }

    /// The hidden traits.
    pub fn traits(&self) -> &Traits {
        &self.traits
    }

    /// The catalogue the patient chooses from.
    pub fn catalogue(&self) -> &Catalogue {
        &self.catalogue
    }

    fn q(&mut self, task: &Task, s: &Counts) -> QTable {
        let length = task.session_length_s.clamp(MIN_SESSION_S, MAX_SESSION_S);
        let key = (task.name.clone(), length.to_bits());
        if !self.planners.contains_key(&key) {
            let w = omega(&self.traits.theta(), self.traits.k(&task.name), task);
            // Cannot fail: θ is finite (validated), the length positive, the catalogue a product.
            let p = Planner::new(&self.catalogue, length, &w, PlannerOptions::default())
                .expect("valid planner inputs");
            self.planners.insert(key.clone(), p);
        }
        self.planners
            .get_mut(&key)
            .expect("inserted above")
            .q_table(s)
    }

    fn sample_seconds(&mut self, b: DurationBucket) -> f64 {
        let rep = b.representative_seconds();
        let (lo, hi) = b.range_seconds();
        let s: f64 = self.rng.random_range((rep - 5.0)..(rep + 10.0));
        (s.clamp(lo, hi - 1e-6) * 10.0).round() / 10.0
    }

    /// Boltzmann choice among `offered` options (any duration) and stop, in state `s`.
    fn choose_counts(
        &mut self,
        task: &Task,
        s: &Counts,
        offered: &[usize],
    ) -> Option<(usize, DurationBucket)> {
        let q = self.q(task, s);
        let alpha = self.traits.rationality;
        let mut acts: Vec<(Option<(usize, DurationBucket)>, f64)> = vec![(None, 0.0)];
        for &o in offered {
            let spec = &self.catalogue.options()[o];
            for b in DurationBucket::ALL {
                acts.push((Some((o, b)), alpha * q.get(spec.group, spec.variant, b)));
            }
        }
        let max = acts.iter().map(|a| a.1).fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = acts.iter().map(|a| (a.1 - max).exp()).sum();
        let mut u: f64 = self.rng.random::<f64>() * total;
        for (a, l) in &acts {
            u -= (l - max).exp();
            if u <= 0.0 {
                return *a;
            }
        }
        acts.last().and_then(|a| a.0)
    }

    /// Step API for the robot agent: what the patient does next in `state`, choosing among
    /// `offered` option ids (all of the catalogue when empty) and stop.
    pub fn choose(
        &mut self,
        task: &Task,
        state: &SessionSoFar,
        offered: &[String],
    ) -> Result<Choice> {
        let s = Counts::from_session_so_far(state, &self.catalogue)?;
        let offered: Vec<usize> = if offered.is_empty() {
            (0..self.catalogue.len()).collect()
        } else {
            offered
                .iter()
                .map(|o| self.catalogue.index_of(o))
                .collect::<Result<_>>()?
        };
        Ok(match self.choose_counts(task, &s, &offered) {
            None => Choice::Stop,
            Some((o, b)) => {
                let duration_s = self.sample_seconds(b);
                Choice::Activity {
                    option: self.catalogue.options()[o].id.clone(),
                    duration_s,
                }
            }
        })
    }

    /// Runs one whole session under `task` (SPEC §5): activities until the patient stops or
    /// elapsed reaches the session length, with a break prompt at [`DEFAULT_BREAK_S`].
    pub fn run_session(&mut self, task: &Task) -> SimulatedSession {
        let all: Vec<usize> = (0..self.catalogue.len()).collect();
        let mut s = Counts::default();
        let mut activities = Vec::new();
        let mut end = End::TimeBudget;
        let mut break_after = None;
        let length = task.session_length_s.clamp(MIN_SESSION_S, MAX_SESSION_S);
        while s.elapsed_s < length && activities.len() < 500 {
            match self.choose_counts(task, &s, &all) {
                None => {
                    end = End::Stopped;
                    break;
                }
                Some((o, b)) => {
                    let secs = self.sample_seconds(b);
                    let spec = &self.catalogue.options()[o];
                    activities.push(Activity::new(spec.id.clone(), secs));
                    s = s.after(spec.group, spec.variant, secs);
                    if break_after.is_none()
                        && s.elapsed_s >= DEFAULT_BREAK_S
                        && s.elapsed_s < length
                    {
                        break_after = Some(activities.len() - 1);
                    }
                }
            }
        }
        let id = self.rng.random::<u128>();
        SimulatedSession {
            record: SessionRecord { activities, end },
            break_after,
            id,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_distinct_and_load_from_json() {
        let mut thetas = Vec::new();
        for p in Traits::PRESETS {
            thetas.push(Traits::preset(p).unwrap().theta().to_vec());
        }
        for i in 0..thetas.len() {
            for j in 0..i {
                assert_ne!(thetas[i], thetas[j]);
            }
        }
        let t: Traits =
            serde_json::from_str(r#"{"liked_groups":["back"],"standing_preference":0.5}"#).unwrap();
        assert_eq!(t.liked_groups, vec![Group::Back]);
        assert_eq!(t.rationality, 3.0);
        assert!(Traits::preset("nobody").is_err());
    }

    #[test]
    fn same_seed_same_sessions() {
        let task = &Task::prehab_tasks(600.0)[3];
        let mut a = SimulatedPatient::new(
            Traits::preset("back_lover").unwrap(),
            Catalogue::prehab_rsi(),
            7,
        )
        .unwrap();
        let mut b = SimulatedPatient::new(
            Traits::preset("back_lover").unwrap(),
            Catalogue::prehab_rsi(),
            7,
        )
        .unwrap();
        let la = a.run_session(task);
        let lb = b.run_session(task);
        assert_eq!(la, lb);
        assert!(!la.record.activities.is_empty());
    }

    #[test]
    fn back_lover_mostly_does_standing_back() {
        let task = &Task::prehab_tasks(600.0)[0];
        let mut p = SimulatedPatient::new(
            Traits::preset("back_lover").unwrap(),
            Catalogue::prehab_rsi(),
            1,
        )
        .unwrap();
        let (mut back, mut wrist, mut standing, mut n) = (0, 0, 0, 0);
        for _ in 0..10 {
            for a in p.run_session(task).record.activities {
                n += 1;
                back += a.option.starts_with("back") as usize;
                wrist += a.option.starts_with("wrists") as usize;
                standing += a.option.ends_with(".standing") as usize;
            }
        }
        assert!(back > wrist * 3, "back {back} wrist {wrist}");
        assert!(standing * 2 > n, "standing {standing} of {n}");
    }

    #[test]
    fn step_api_refuses_unknown_options() {
        let mut p = SimulatedPatient::new(Traits::default(), Catalogue::prehab_rsi(), 1).unwrap();
        let task = &Task::prehab_tasks(600.0)[0];
        let err = p
            .choose(task, &SessionSoFar::default(), &["elbow.x".to_string()])
            .unwrap_err();
        assert_eq!(err, Error::UnknownOption("elbow.x".into()));
        assert!(p.choose(task, &SessionSoFar::default(), &[]).is_ok());
    }
}
