//! Observed sessions as inference reads them: the task each ran under and its trajectory, and
//! their validation against the tasks and the catalogue.
use serde::{Deserialize, Serialize};

use crate::catalogue::Catalogue;
use crate::error::{Error, Result};
use crate::task::Task;
use crate::trajectory::{MAX_ACTIVITIES, MAX_ACTIVITY_S, Trajectory};

/// One observed session: the task it ran under and its trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Task (advice set) name.
    pub task: String,
    /// The session.
    pub trajectory: Trajectory,
}

/// Validates observations against tasks and catalogue; returns (task index, observation).
pub(crate) fn check_observations<'a>(
    catalogue: &Catalogue,
    tasks: &[Task],
    observations: &'a [Observation],
) -> Result<Vec<(usize, &'a Observation)>> {
    for t in tasks {
        t.validate()?;
    }
    observations
        .iter()
        .map(|o| {
            let ti = tasks
                .iter()
                .position(|t| t.name == o.task)
                .ok_or_else(|| Error::UnknownTask(o.task.clone()))?;
            if o.trajectory.steps.len() > MAX_ACTIVITIES {
                return Err(Error::invalid("trajectory.steps", "too many activities"));
            }
            for s in &o.trajectory.steps {
                if !s.duration_s.is_finite() || !(0.0..=MAX_ACTIVITY_S).contains(&s.duration_s) {
                    return Err(Error::invalid(
                        "trajectory.steps.duration_s",
                        format!("{} is not a plausible duration", s.duration_s),
                    ));
                }
                let spec = catalogue
                    .options()
                    .get(s.option)
                    .ok_or_else(|| Error::UnknownOption(format!("#{}", s.option)))?;
                if spec.group != s.group || spec.variant != s.variant {
                    return Err(Error::UnknownOption(spec.id.clone()));
                }
            }
            Ok((ti, o))
        })
        .collect()
}
