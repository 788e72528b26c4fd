//! Advice sets (tasks) and their known reward R_i: +1 on `act.group.<g>` for each targeted group.
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::features::{ACT_GROUP, Group, N_FEATURES};

/// Shortest session length a goal may have, seconds.
pub const MIN_SESSION_S: f64 = 60.0;
/// Longest session length a goal may have, seconds.
pub const MAX_SESSION_S: f64 = 3600.0;

/// An advice set with the session length of the goal it runs under.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Advice-set key, e.g. `pelvic_tilt`.
    pub name: String,
    /// Groups the advice targets.
    pub target_groups: Vec<Group>,
    /// The goal's session length in seconds (60 … 3600).
    pub session_length_s: f64,
}

impl Task {
    /// A task; call [`Task::validate`] before use on user data.
    pub fn new(name: impl Into<String>, target_groups: Vec<Group>, session_length_s: f64) -> Task {
        Task {
            name: name.into(),
            target_groups,
            session_length_s,
        }
    }

    /// Checks the name and the session length (60 … 3600 s).
    pub fn validate(&self) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(Error::invalid("task.name", "is empty"));
        }
        if !(MIN_SESSION_S..=MAX_SESSION_S).contains(&self.session_length_s) {
            return Err(Error::invalid(
                "task.session_length_s",
                format!("{} is outside 60 … 3600 s", self.session_length_s),
            ));
        }
        Ok(())
    }

    /// The known task reward R_i (SPEC §3).
    pub fn reward(&self) -> [f64; N_FEATURES] {
        let mut r = [0.0; N_FEATURES];
        for g in &self.target_groups {
            r[ACT_GROUP + g.index()] = 1.0;
        }
        r
    }

    /// Whether the task targets a group.
    pub fn targets(&self, g: Group) -> bool {
        self.target_groups.contains(&g)
    }

    /// The six advice sets of the prehabilitation study (SPEC §2), with the given session length.
    pub fn prehab_tasks(session_length_s: f64) -> Vec<Task> {
        use Group::*;
        [
            ("forward_head_posture", vec![Neck]),
            ("kyphotic_posture", vec![Pecs, Traps]),
            ("wrist_tension", vec![Wrists]),
            ("pelvic_tilt", vec![Back]),
            ("hip_knee_flexion", vec![Hips, Hamstrings]),
            ("limited_hallux_dorsiflexion", vec![Toes]),
        ]
        .into_iter()
        .map(|(n, g)| Task::new(n, g, session_length_s))
        .collect()
    }
}

/// ω_i = θ + k·R_i, the patient's reward in a task.
pub fn omega(theta: &[f64], k: f64, task: &Task) -> [f64; N_FEATURES] {
    let r = task.reward();
    let mut w = [0.0; N_FEATURES];
    for i in 0..N_FEATURES {
        w[i] = theta.get(i).copied().unwrap_or(0.0) + k * r[i];
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_reward_is_one_on_targeted_groups_only() {
        let t = &Task::prehab_tasks(600.0)[1];
        let r = t.reward();
        assert_eq!(r.iter().sum::<f64>(), 2.0);
        assert_eq!(r[ACT_GROUP + Group::Pecs.index()], 1.0);
        assert_eq!(r[ACT_GROUP + Group::Traps.index()], 1.0);
    }

    #[test]
    fn session_length_outside_range_is_invalid() {
        assert!(Task::new("x", vec![], 30.0).validate().is_err());
        assert!(Task::new("x", vec![], 3601.0).validate().is_err());
        assert!(Task::new("x", vec![], 3600.0).validate().is_ok());
    }
}
