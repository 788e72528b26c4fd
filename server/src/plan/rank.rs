//! Ranking options for a goal with the patient's model, or with the advice alone before any
//! model exists (θ = 0, k = 1: advised groups first, the rest tied), then ordered by the goal's
//! steering.
//!
//! Every plan request and `POST /robot/rank` of a patient ranks under the same model, so the
//! server keeps the rankers of its last few models ([`RANKERS`]): a new model costs one planner
//! build (a few milliseconds), the same model again microseconds.
use anyhow::Context;
use orirl::features::{Group, N_FEATURES};
use orirl::ranking::RankerCache;
use orirl::task::Task;
use orirl::trajectory::SessionSoFar;
use protocol::{CatalogueEntry, PlanGoal, PlanModel, RankedOption, SessionState};

/// The server's ranker cache, shared by every request (it locks inside).
pub static RANKERS: RankerCache = RankerCache::new(orirl::ranking::DEFAULT_RANKER_CACHE);

/// Every offered option for the state under today's `goal`, best first as the goal's steering
/// orders it ([`protocol::steer`], the rule the robot re-ranks with too). `model` is `None`
/// before the first model. `entries` is the whole catalogue (retired options too: the state may
/// hold one done earlier), `offered` the options a plan offers now; only those are ranked in the
/// answer.
pub fn rank(
    entries: &[CatalogueEntry],
    offered: &[CatalogueEntry],
    goal: &PlanGoal,
    model: Option<&PlanModel>,
    state: &SessionState,
) -> anyhow::Result<Vec<RankedOption>> {
    let catalogue = crate::service::catalogue::engine_catalogue(entries).context("catalogue")?;
    let groups = goal
        .target_groups
        .iter()
        .map(|g| Group::parse(g))
        .collect::<Result<Vec<_>, _>>()
        .context("advice set groups")?;
    let task = Task::new("today", groups, goal.session_length_s);
    let zero = [0.0; N_FEATURES];
    let ranked = RANKERS.rank(
        &catalogue,
        &task,
        model.map_or(&zero[..], |m| m.theta.as_slice()),
        model.map_or(1.0, |m| m.k),
        &SessionSoFar::from(state),
    )?;
    let ranked = ranked
        .into_iter()
        .map(RankedOption::from)
        .filter(|r| offered.iter().any(|o| o.id == r.option))
        .collect();
    Ok(protocol::steer(
        ranked,
        offered,
        &goal.target_groups,
        goal.steering,
    ))
}
