//! Observed sessions as MDP trajectories: a session record (the options done with their measured
//! seconds, and how the session ended) becomes activities with duration buckets and elapsed time,
//! an end, its discounted feature sum and its observed choices.
//!
//! The records are the engine's own: the wire's session logs and states convert to them outside
//! this crate (in `protocol::engine`).
use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::features::{Counts, DurationBucket, GAMMA, Group, N_FEATURES, Variant, add_phi};

/// Longest activity a log may hold, seconds; longer ones are refused as absurd. Part of the
/// limits [`SessionRecord::check`] applies, which the server's upload validation applies too.
pub const MAX_ACTIVITY_S: f64 = 4.0 * 3600.0;
/// Most activities a session may hold; more are refused as absurd (an hour of 18 s activities).
/// Part of the limits [`SessionRecord::check`] applies.
pub const MAX_ACTIVITIES: usize = 200;

/// One activity of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Index of the option in the catalogue.
    pub option: usize,
    /// The option's group.
    pub group: Group,
    /// The option's variant.
    pub variant: Variant,
    /// Measured seconds.
    pub duration_s: f64,
    /// Bucket of the measured seconds.
    pub bucket: DurationBucket,
}

/// How a trajectory ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// The patient chose `stop`.
    Stopped,
    /// Elapsed reached the session length.
    TimeBudget,
    /// Cut off; the end is not a patient choice.
    Aborted,
}

/// An action of the MDP: an option for a duration bucket, or stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Action {
    /// Do option (catalogue index) for a duration bucket.
    Activity {
        /// Catalogue index.
        option: usize,
        /// Duration bucket.
        bucket: DurationBucket,
    },
    /// End the session.
    Stop,
}

/// An observed choice: the state it was made in and the action taken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Choice {
    /// The state before the choice.
    pub state: Counts,
    /// What the patient did.
    pub action: Action,
}

/// One activity of a session record: the option done and its measured seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Activity {
    /// Option id, as in the catalogue.
    pub option: String,
    /// Measured seconds.
    pub duration_s: f64,
}

impl Activity {
    /// An activity of `option` lasting `duration_s` seconds.
    pub fn new(option: impl Into<String>, duration_s: f64) -> Activity {
        Activity {
            option: option.into(),
            duration_s,
        }
    }
}

/// A finished session as the engine reads it: the activities in order and how it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionRecord {
    /// Activities in order.
    pub activities: Vec<Activity>,
    /// How it ended.
    pub end: End,
}

impl SessionRecord {
    /// The engine's limits on a record, in one place: at most [`MAX_ACTIVITIES`] activities,
    /// each lasting a finite 0 … [`MAX_ACTIVITY_S`] seconds. A record that passes, with options
    /// of the catalogue, becomes a trajectory ([`Trajectory::from_record`]) that inference can
    /// learn from; an uploader that accepts only such records never hands the engine one it
    /// refuses. The error's field is the record's JSON path (`activities`,
    /// `activities[3].duration_s`).
    pub fn check(&self) -> Result<()> {
        if self.activities.len() > MAX_ACTIVITIES {
            return Err(Error::invalid(
                "activities",
                format!(
                    "a session holds at most {MAX_ACTIVITIES} activities, not {}",
                    self.activities.len()
                ),
            ));
        }
        for (i, a) in self.activities.iter().enumerate() {
            if !a.duration_s.is_finite() || !(0.0..=MAX_ACTIVITY_S).contains(&a.duration_s) {
                return Err(Error::invalid(
                    &format!("activities[{i}].duration_s"),
                    format!(
                        "{} s is not a plausible duration (0 to {MAX_ACTIVITY_S} s)",
                        a.duration_s
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A session in progress: the activities done so far (the state a ranking or the simulator's
/// step API is asked for).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SessionSoFar {
    /// Activities done so far, in order.
    pub activities: Vec<Activity>,
}

/// A session as a trajectory of the session MDP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Activities in order.
    pub steps: Vec<Step>,
    /// How it ended.
    pub end: End,
    /// The session length of the goal it ran under.
    pub session_length_s: f64,
}

impl Trajectory {
    /// Converts a session record that passes [`SessionRecord::check`]; options must be in the
    /// catalogue.
    pub fn from_record(
        record: &SessionRecord,
        catalogue: &Catalogue,
        session_length_s: f64,
    ) -> Result<Trajectory> {
        record.check()?;
        let mut steps = Vec::with_capacity(record.activities.len());
        for a in &record.activities {
            let option = catalogue.index_of(&a.option)?;
            let spec = &catalogue.options()[option];
            steps.push(Step {
                option,
                group: spec.group,
                variant: spec.variant,
                duration_s: a.duration_s,
                bucket: DurationBucket::from_seconds(a.duration_s),
            });
        }
        Ok(Trajectory {
            steps,
            end: record.end,
            session_length_s,
        })
    }

    /// Total measured seconds of the activities.
    pub fn total_duration_s(&self) -> f64 {
        self.steps.iter().map(|s| s.duration_s).sum()
    }

    /// The states before each step, then the final state.
    pub fn states(&self) -> Vec<Counts> {
        let mut out = Vec::with_capacity(self.steps.len() + 1);
        let mut s = Counts::default();
        out.push(s);
        for st in &self.steps {
            s = s.after(st.group, st.variant, st.duration_s);
            out.push(s);
        }
        out
    }

    /// The discounted feature sum Σ_t γ^t φ(s_{t+1}) over the observed activities (measured seconds).
    pub fn feature_sum(&self) -> [f64; N_FEATURES] {
        let mut mu = [0.0; N_FEATURES];
        let mut s = Counts::default();
        let mut w = 1.0;
        for st in &self.steps {
            add_phi(
                &s,
                st.group,
                st.variant,
                st.bucket,
                st.duration_s,
                w,
                &mut mu,
            );
            s = s.after(st.group, st.variant, st.duration_s);
            w *= GAMMA;
        }
        mu
    }

    /// The observed choices: every activity started while the session was still running
    /// (elapsed below the session length), then `stop` if the patient stopped before the end.
    /// An aborted end, and activities logged after the time budget was reached, are no choices.
    pub fn choices(&self) -> Vec<Choice> {
        let mut out = Vec::with_capacity(self.steps.len() + 1);
        let mut s = Counts::default();
        for st in &self.steps {
            if s.elapsed_s >= self.session_length_s {
                return out;
            }
            out.push(Choice {
                state: s,
                action: Action::Activity {
                    option: st.option,
                    bucket: st.bucket,
                },
            });
            s = s.after(st.group, st.variant, st.duration_s);
        }
        if self.end == End::Stopped && s.elapsed_s < self.session_length_s {
            out.push(Choice {
                state: s,
                action: Action::Stop,
            });
        }
        out
    }
}

/// The discounted feature sum of a planned sequence of (group, variant, bucket) at representative seconds.
pub fn planned_feature_sum(
    steps: &[(Group, Variant, DurationBucket)],
    start: &Counts,
) -> [f64; N_FEATURES] {
    let mut mu = [0.0; N_FEATURES];
    let mut s = *start;
    let mut w = 1.0;
    for &(g, v, b) in steps {
        let secs = b.representative_seconds();
        add_phi(&s, g, v, b, secs, w, &mut mu);
        s = s.after(g, v, secs);
        w *= GAMMA;
    }
    mu
}

impl Counts {
    /// The state of a session in progress (activities with measured seconds).
    pub fn from_session_so_far(state: &SessionSoFar, catalogue: &Catalogue) -> Result<Counts> {
        let mut s = Counts::default();
        for (i, a) in state.activities.iter().enumerate() {
            let o = catalogue.get(&a.option)?;
            if !a.duration_s.is_finite() || a.duration_s < 0.0 || a.duration_s > MAX_ACTIVITY_S {
                return Err(Error::invalid(
                    &format!("state.activities[{i}].duration_s"),
                    "is not a plausible duration",
                ));
            }
            s = s.after(o.group, o.variant, a.duration_s);
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(acts: &[(&str, f64)], end: End) -> SessionRecord {
        SessionRecord {
            activities: acts.iter().map(|(o, d)| Activity::new(*o, *d)).collect(),
            end,
        }
    }

    #[test]
    fn patient_stop_is_a_choice_but_abort_is_not() {
        let c = Catalogue::prehab_rsi();
        let stopped =
            Trajectory::from_record(&log(&[("neck.standing", 95.0)], End::Stopped), &c, 600.0)
                .unwrap();
        let ch = stopped.choices();
        assert_eq!(ch.len(), 2);
        assert_eq!(ch[1].action, Action::Stop);
        assert_eq!(
            ch[0].action,
            Action::Activity {
                option: 0,
                bucket: DurationBucket::D1
            }
        );
        let aborted =
            Trajectory::from_record(&log(&[("neck.standing", 95.0)], End::Aborted), &c, 600.0)
                .unwrap();
        assert_eq!(aborted.choices().len(), 1);
    }

    #[test]
    fn activities_after_the_time_budget_are_not_choices() {
        let c = Catalogue::prehab_rsi();
        let t = Trajectory::from_record(
            &log(
                &[("neck.standing", 200.0), ("back.standing", 50.0)],
                End::TimeBudget,
            ),
            &c,
            180.0,
        )
        .unwrap();
        assert_eq!(t.choices().len(), 1);
        assert_eq!(t.total_duration_s(), 250.0);
    }

    #[test]
    fn feature_sum_discounts_each_activity() {
        let c = Catalogue::prehab_rsi();
        let t = Trajectory::from_record(
            &log(
                &[("neck.standing", 30.0), ("neck.standing", 30.0)],
                End::TimeBudget,
            ),
            &c,
            600.0,
        )
        .unwrap();
        let mu = t.feature_sum();
        assert!((mu[0] - (1.0 + GAMMA)).abs() < 1e-12);
        // X.neck is 1 then 2.
        assert!((mu[crate::features::X] - (1.0 + 2.0 * GAMMA)).abs() < 1e-12);
        // T.0 then T.1 (elapsed 30 then 60).
        assert!((mu[crate::features::T] - 1.0).abs() < 1e-12);
        assert!((mu[crate::features::T + 1] - GAMMA).abs() < 1e-12);
    }

    #[test]
    fn unknown_options_and_absurd_durations_are_refused() {
        let c = Catalogue::prehab_rsi();
        assert_eq!(
            Trajectory::from_record(
                &log(&[("elbow.standing", 30.0)], End::TimeBudget),
                &c,
                600.0
            )
            .unwrap_err(),
            Error::UnknownOption("elbow.standing".into())
        );
        assert!(
            Trajectory::from_record(&log(&[("neck.standing", -1.0)], End::TimeBudget), &c, 600.0)
                .is_err()
        );
        assert!(
            Trajectory::from_record(
                &log(&[("neck.standing", f64::NAN)], End::TimeBudget),
                &c,
                600.0
            )
            .is_err()
        );
    }

    #[test]
    fn a_record_at_the_limits_passes_and_one_past_them_names_its_field() {
        let c = Catalogue::prehab_rsi();
        let full = log(&[("neck.standing", 0.0); MAX_ACTIVITIES], End::Stopped);
        assert!(full.check().is_ok());
        assert!(Trajectory::from_record(&full, &c, 600.0).is_ok());
        let over = log(&[("neck.standing", 0.0); MAX_ACTIVITIES + 1], End::Stopped);
        assert!(matches!(over.check(), Err(Error::Invalid { field, .. }) if field == "activities"));
        let long = log(
            &[
                ("neck.standing", 1.0),
                ("neck.standing", MAX_ACTIVITY_S + 1.0),
            ],
            End::Stopped,
        );
        assert!(matches!(
            long.check(),
            Err(Error::Invalid { field, .. }) if field == "activities[1].duration_s"
        ));
        assert!(
            log(&[("neck.standing", MAX_ACTIVITY_S)], End::Stopped)
                .check()
                .is_ok()
        );
    }
}
