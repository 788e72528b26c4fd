//! Ranking options for a goal with the patient's model, or with the advice alone before any
//! model exists (θ = 0, k = 1: advised groups first, the rest tied).
//!
//! Every plan request and `POST /robot/rank` of a patient ranks under the same model, so the
//! server keeps the rankers of its last few models ([`RANKERS`]): a new model costs one planner
//! build (a few milliseconds), the same model again microseconds.
use anyhow::Context;
use orirl::features::{Group, N_FEATURES};
use orirl::ranking::RankerCache;
use orirl::task::Task;
use orirl::trajectory::SessionSoFar;
use protocol::{CatalogueEntry, RankedOption, SessionState};

/// The server's ranker cache, shared by every request (it locks inside).
pub static RANKERS: RankerCache = RankerCache::new(orirl::ranking::DEFAULT_RANKER_CACHE);

/// Every offered option for the state, best first. `theta` is `None` before the first model.
/// `entries` is the whole catalogue (retired options too: the state may hold one done earlier),
/// `offered` the options a plan offers now; only those are ranked in the answer.
pub fn rank(
    entries: &[CatalogueEntry],
    offered: &[CatalogueEntry],
    target_groups: &[String],
    session_length_s: f64,
    theta: Option<&[f64]>,
    k: f64,
    state: &SessionState,
) -> anyhow::Result<Vec<RankedOption>> {
    let mut ranked = rank_with(
        &RANKERS,
        entries,
        target_groups,
        session_length_s,
        theta,
        k,
        state,
    )?;
    ranked.retain(|r| offered.iter().any(|o| o.id == r.option));
    Ok(ranked)
}

/// Every option of `entries` for the state, best first, with a given ranker cache.
pub fn rank_with(
    rankers: &RankerCache,
    entries: &[CatalogueEntry],
    target_groups: &[String],
    session_length_s: f64,
    theta: Option<&[f64]>,
    k: f64,
    state: &SessionState,
) -> anyhow::Result<Vec<RankedOption>> {
    let catalogue = crate::service::catalogue::engine_catalogue(entries).context("catalogue")?;
    let groups = target_groups
        .iter()
        .map(|g| Group::parse(g))
        .collect::<Result<Vec<_>, _>>()
        .context("advice set groups")?;
    let task = Task::new("today", groups, session_length_s);
    let zero = [0.0; N_FEATURES];
    let ranked = rankers.rank(
        &catalogue,
        &task,
        theta.unwrap_or(&zero),
        k,
        &SessionSoFar::from(state),
    )?;
    Ok(ranked.into_iter().map(RankedOption::from).collect())
}
