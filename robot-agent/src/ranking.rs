//! Offline ranking: re-rank the options for the session so far with the model the plan shipped.
//!
//! With a model, the ranking comes from orirl (Q-values under θ + k·R in the current state, with
//! reasons), the same computation the server ranks with, so the robot needs no network to adapt
//! the menu after each activity. Without a model, or if the model cannot be used, the plan's own
//! ranking order is used unchanged. Either way the goal's steering orders the menu by the rule
//! the server ranks with ([`protocol::steer`]): the same model and state give the same menu
//! online and offline.
use orirl::catalogue::Catalogue;
use orirl::features::{Group, N_FEATURES, feature_index};
use orirl::planner::PlannerOptions;
use orirl::task::Task;
use orirl::trajectory::SessionSoFar;
use protocol::{Plan, PlanGoal, PlanModel, RankedOption, SessionState};

/// Planner settings on the robot. The exact group lattice of a 600 s session takes ~40 MB; a
/// lattice capped at 20 000 points with a 256-wide beam beyond it keeps the agent small.
/// Measured against the exact planner on 20 random models × 6 states of a session (example
/// `beam_vs_exact`): the same best option in 120 of 120 states, scores within 1.5.
pub const ROBOT_PLANNER: PlannerOptions = PlannerOptions {
    max_exact_states: 20_000,
    beam_width: 256,
};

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

/// What a model ranking needs, checked once per session.
struct Model {
    catalogue: Catalogue,
    task: Task,
    theta: Vec<f64>,
    k: f64,
}

impl Model {
    fn of(m: &PlanModel, g: &PlanGoal, plan: &Plan) -> Result<Model, String> {
        let model = Model {
            catalogue: protocol::engine::catalogue(&plan.catalogue).map_err(|e| e.to_string())?,
            task: task_of(g),
            theta: theta_of(m)?,
            k: m.k,
        };
        model.ranker()?; // refuse now what would fail at every choice
        Ok(model)
    }

    fn ranker(&self) -> Result<orirl::ranking::Ranker, String> {
        orirl::ranking::Ranker::new(
            &self.catalogue,
            &self.task,
            &self.theta,
            self.k,
            ROBOT_PLANNER,
        )
        .map_err(|e| e.to_string())
    }
}

/// Ranks options for one plan over a session.
pub struct Ranker<'a> {
    plan: &'a Plan,
    model: Option<Model>,
}

impl<'a> Ranker<'a> {
    /// A ranker for `plan`: model-based when the plan carries a usable model.
    pub fn new(plan: &'a Plan) -> Self {
        let model = match (&plan.model, &plan.goal) {
            (Some(m), Some(g)) => match Model::of(m, g, plan) {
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

    /// Whether rankings come from the plan's model (rather than its fixed order).
    pub fn uses_model(&self) -> bool {
        self.model.is_some()
    }

    /// Every option for `state`, best first.
    ///
    /// The start state's ranking is the plan's own (the server ranked and steered it with the
    /// exact planner); later states are ranked and steered here. A planner is built per call and
    /// dropped after it: its beam caches grow by about a megabyte per call and are of no use once
    /// the state moved on.
    pub fn rank(&mut self, state: &SessionState) -> Vec<RankedOption> {
        if let Some(m) = &self.model
            && (!state.activities.is_empty() || self.plan.ranking.is_empty())
        {
            match m.ranker().and_then(|mut r| {
                r.rank(&SessionSoFar::from(state))
                    .map_err(|e| e.to_string())
            }) {
                Ok(ranked) => {
                    let ranked = ranked.into_iter().map(Into::into).collect();
                    return match &self.plan.goal {
                        Some(g) => protocol::steer(
                            ranked,
                            &self.plan.catalogue,
                            &g.target_groups,
                            g.steering,
                        ),
                        None => ranked,
                    };
                }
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
    fn a_model_re_ranks_after_each_activity_and_the_start_uses_the_plans_ranking() {
        let p = with_model(&[
            ("act.group.back", 2.0),
            ("act.standing", 0.5),
            ("T.9", -4.0),
        ]);
        let mut r = Ranker::new(&p);
        assert!(r.uses_model());
        assert_eq!(
            r.rank(&SessionState::default()),
            p.ranking,
            "the server ranked the start"
        );
        let one = SessionState {
            activities: vec![StateActivity {
                option: "neck.standing".into(),
                duration_s: 60.0,
            }],
        };
        let first = r.rank(&one);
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
    fn the_local_re_ranking_follows_the_goals_steering() {
        // A patient who avoids back exercises, on a day the advice is for the back.
        let mut p = with_model(&[("act.group.back", -3.0), ("act.group.neck", 1.0)]);
        let one = SessionState {
            activities: vec![StateActivity {
                option: "hips.standing".into(),
                duration_s: 60.0,
            }],
        };
        let best_back = |r: &[RankedOption]| {
            r.iter()
                .position(|o| o.option.starts_with("back."))
                .unwrap()
        };
        let steered = Ranker::new(&p).rank(&one);
        assert!(best_back(&steered) < 3, "{steered:?}");
        assert!(
            steered[best_back(&steered)].reasons[0].contains("moved up from"),
            "{steered:?}"
        );
        p.goal.as_mut().unwrap().steering = protocol::Steering::Preference;
        let model = Ranker::new(&p).rank(&one);
        assert!(best_back(&model) >= 3, "{model:?}");
        assert!(model.windows(2).all(|w| w[0].score >= w[1].score));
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
