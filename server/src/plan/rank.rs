//! Ranking options for a goal with the patient's model, or with the advice alone before any
//! model exists (θ = 0, k = 1: advised groups first, the rest tied).
use anyhow::Context;
use orirl::catalogue::Catalogue;
use orirl::features::{Group, N_FEATURES};
use orirl::task::Task;
use protocol::{CatalogueEntry, RankedOption, SessionState};

/// Every option for the state, best first. `theta` is `None` before the first model.
pub fn rank(
    entries: &[CatalogueEntry],
    target_groups: &[String],
    session_length_s: f64,
    theta: Option<&[f64]>,
    k: f64,
    state: &SessionState,
) -> anyhow::Result<Vec<RankedOption>> {
    let catalogue = Catalogue::from_protocol(entries).context("catalogue")?;
    let groups = target_groups
        .iter()
        .map(|g| Group::parse(g))
        .collect::<Result<Vec<_>, _>>()
        .context("advice set groups")?;
    let task = Task::new("today", groups, session_length_s);
    let zero = [0.0; N_FEATURES];
    Ok(orirl::ranking::rank_protocol(
        &catalogue,
        &task,
        theta.unwrap_or(&zero),
        k,
        state,
    )?)
}
