//! Offline ranking: re-rank the options for the session so far with the model the plan shipped.
//!
//! With a model, the ranking comes from orirl (Q-values under θ + k·R in the current state, with
//! reasons), the same computation the server ranks with, so the robot needs no network to adapt
//! the menu after each activity. Without a model, or if the model cannot be used, the plan's own
//! ranking order is used unchanged.
use orirl::catalogue::Catalogue;
use orirl::features::{Group, N_FEATURES, feature_index};
use orirl::planner::PlannerOptions;
use orirl::task::Task;
use protocol::{Plan, PlanGoal, PlanModel, RankedOption, SessionState};

/// The advice set of `goal` as an orirl task (groups the engine does not know are left out).
pub fn task_of(goal: &PlanGoal) -> Task {
    let groups = goal
        .target_groups
        .iter()
        .filter_map(|g| Group::parse(g).ok())
        .collect();
    Task::new(goal.advice_set.clone(), groups, goal.session_length_s)
}

/// θ in SPEC order from the plan's named weights.
fn theta_of(model: &PlanModel) -> Result<Vec<f64>, String> {
    let mut theta = vec![0.0; N_FEATURES];
    for (name, w) in model.feature_names.iter().zip(&model.theta) {
        let i = feature_index(name).ok_or_else(|| format!("unknown feature `{name}`"))?;
        theta[i] = *w;
    }
    Ok(theta)
}

/// Ranks options for one plan over a session.
pub struct Ranker<'a> {
    plan: &'a Plan,
    model: Option<orirl::ranking::Ranker>,
}

impl<'a> Ranker<'a> {
    /// A ranker for `plan`: model-based when the plan carries a usable model.
    pub fn new(plan: &'a Plan) -> Self {
        let model = match (&plan.model, &plan.goal) {
            (Some(m), Some(g)) => match Self::build(m, g, plan) {
                Ok(r) => Some(r),
                Err(e) => {
                    eprintln!(
                        "robot-agent: warning: cannot rank with model {}: {e}; using the plan's order",
                        m.model_version
                    );
                    None
                }
            },
            _ => None,
        };
        Ranker { plan, model }
    }

    fn build(m: &PlanModel, g: &PlanGoal, plan: &Plan) -> Result<orirl::ranking::Ranker, String> {
        let catalogue = Catalogue::from_protocol(&plan.catalogue).map_err(|e| e.to_string())?;
        let theta = theta_of(m)?;
        orirl::ranking::Ranker::new(
            &catalogue,
            &task_of(g),
            &theta,
            m.k,
            PlannerOptions::default(),
        )
        .map_err(|e| e.to_string())
    }

    /// Whether rankings come from the plan's model (rather than its fixed order).
    pub fn uses_model(&self) -> bool {
        self.model.is_some()
    }

    /// Every option for `state`, best first.
    pub fn rank(&mut self, state: &SessionState) -> Vec<RankedOption> {
        if let Some(r) = &mut self.model {
            match r.rank(state) {
                Ok(ranked) => return ranked.into_iter().map(Into::into).collect(),
                Err(e) => eprintln!(
                    "robot-agent: warning: model ranking failed ({e}); using the plan's order"
                ),
            }
        }
        self.plan.ranking.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan_cache::tests::plan;
    use orirl::features::FEATURE_NAMES;
    use protocol::StateActivity;

    fn with_model(weights: &[(&str, f64)]) -> Plan {
        let mut p = plan(1);
        p.model = Some(PlanModel {
            model_version: 3,
            estimator: "likelihood".into(),
            feature_names: weights.iter().map(|(n, _)| n.to_string()).collect(),
            theta: weights.iter().map(|(_, w)| *w).collect(),
            k: 0.0,
        });
        p
    }

    #[test]
    fn without_a_model_the_plans_order_is_kept() {
        let p = plan(1);
        let mut r = Ranker::new(&p);
        assert!(!r.uses_model());
        assert_eq!(r.rank(&SessionState::default()), p.ranking);
    }

    #[test]
    fn a_model_ranks_the_liked_option_first_and_re_ranks_after_an_activity() {
        let p = with_model(&[
            ("act.group.back", 2.0),
            ("act.standing", 0.5),
            ("T.9", -4.0),
        ]);
        let mut r = Ranker::new(&p);
        assert!(r.uses_model());
        let first = r.rank(&SessionState::default());
        assert_eq!(first.len(), 16);
        assert_eq!(first[0].option, "back.standing", "{first:?}");
        assert!(
            first[0].reasons.iter().any(|w| w.contains("standing")),
            "{first:?}"
        );
        // Eight minutes in, with a heavy cost on the last time bucket, the scores must change.
        let done = (0..4)
            .map(|_| StateActivity {
                option: "back.standing".into(),
                duration_s: 120.0,
            })
            .collect();
        let after = r.rank(&SessionState { activities: done });
        let score = |v: &[RankedOption]| {
            v.iter()
                .find(|o| o.option == "back.standing")
                .unwrap()
                .score
        };
        assert!((score(&after) - score(&first)).abs() > 1e-6, "{after:?}");
    }

    #[test]
    fn a_model_with_unknown_feature_names_falls_back_to_the_plans_order() {
        let p = with_model(&[("act.group.elbows", 1.0)]);
        let mut r = Ranker::new(&p);
        assert!(!r.uses_model());
        assert_eq!(r.rank(&SessionState::default()), p.ranking);
    }

    #[test]
    fn a_full_spec_order_theta_is_accepted() {
        let names: Vec<(&str, f64)> = FEATURE_NAMES.iter().map(|n| (*n, 0.0)).collect();
        assert!(Ranker::new(&with_model(&names)).uses_model());
    }
}
