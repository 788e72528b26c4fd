//! The last good plan on disk, so the robot runs sessions when the server cannot be reached.
//!
//! A plan is checked before it replaces the cached one ([`check_plan`]): its execution graph must
//! pass [`protocol::ExecutionGraph::validate`], the same check the server made, and its model must
//! be usable. A plan that fails is refused and the previous one stays.
use std::fs;
use std::io;

use protocol::Plan;
use serde::{Deserialize, Serialize};
use time::OffsetDateTime;

use crate::datadir::DataDir;
use crate::durable;

/// A plan with the ETag it came with and when it was fetched.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CachedPlan {
    /// The plan.
    pub plan: Plan,
    /// The server's ETag for it, sent back as `If-None-Match`.
    pub etag: Option<String>,
    /// When it was fetched.
    #[serde(with = "time::serde::rfc3339")]
    pub fetched_at: OffsetDateTime,
}

/// Why a plan was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The graph failed validation.
    #[error("execution graph refused: {0}")]
    Graph(#[from] protocol::GraphError),
    /// The plan has a goal but no graph to run it with.
    #[error("plan has a goal but no execution graph")]
    MissingGraph,
    /// The model cannot be used.
    #[error("model refused: {0}")]
    Model(String),
    /// The ranking names an option outside the catalogue.
    #[error("ranking names option `{0}`, which is not in the catalogue")]
    UnknownOption(String),
}

/// Check a plan the way the robot must before running it.
pub fn check_plan(plan: &Plan) -> Result<(), PlanError> {
    match (&plan.goal, &plan.graph) {
        (Some(_), None) => return Err(PlanError::MissingGraph),
        (_, Some(g)) => g.validate()?,
        (None, None) => {}
    }
    if let Some(m) = &plan.model {
        if m.theta.len() != m.feature_names.len() {
            return Err(PlanError::Model(format!(
                "{} weights for {} feature names",
                m.theta.len(),
                m.feature_names.len()
            )));
        }
        if !m.theta.iter().chain([&m.k]).all(|w| w.is_finite()) {
            return Err(PlanError::Model("a weight is not a finite number".into()));
        }
    }
    if let Some(r) = plan
        .ranking
        .iter()
        .find(|r| !plan.catalogue.iter().any(|c| c.id == r.option))
    {
        return Err(PlanError::UnknownOption(r.option.clone()));
    }
    Ok(())
}

/// Read the cached plan. A missing file is `Ok(None)`; an unreadable or corrupt one is an error the
/// caller reports (the agent then behaves as if it had no plan and fetches a fresh one).
pub fn load(dir: &DataDir) -> io::Result<Option<CachedPlan>> {
    let bytes = match fs::read(dir.plan_file()) {
        Ok(b) => b,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e),
    };
    serde_json::from_slice(&bytes).map(Some).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("corrupt plan cache: {e}"),
        )
    })
}

/// Write the plan atomically (temp file, fsync, rename, fsync dir).
pub fn store(dir: &DataDir, cached: &CachedPlan) -> io::Result<()> {
    let bytes = serde_json::to_vec_pretty(cached).map_err(io::Error::other)?;
    durable::atomic_write(&dir.plan_file(), &bytes)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use protocol::{
        CatalogueEntry, Edge, ExecutionGraph, Guard, Node, NodeKind, PlanGoal, RankedOption,
    };
    use uuid::Uuid;

    const GROUPS: [&str; 8] = [
        "neck",
        "pecs",
        "traps",
        "wrists",
        "back",
        "hips",
        "hamstrings",
        "toes",
    ];

    pub(crate) fn catalogue() -> Vec<CatalogueEntry> {
        GROUPS
            .iter()
            .flat_map(|g| {
                ["standing", "non_standing"].map(|v| CatalogueEntry {
                    id: format!("{g}.{v}"),
                    group: (*g).into(),
                    variant: v.into(),
                    title: format!("{g} ({v})"),
                    instructions: format!("Stretch your {g}."),
                    media_url: None,
                })
            })
            .collect()
    }

    /// The graph shape the server compiles (greet, advice, choose/perform loop, break, farewell).
    pub(crate) fn graph(length: f64, break_at: f64) -> ExecutionGraph {
        let n = |id: &str, kind| Node {
            id: id.into(),
            kind,
        };
        let e = |from: &str, to: &str, guard| Edge {
            from: from.into(),
            to: to.into(),
            guard,
        };
        ExecutionGraph {
            version: 1,
            start: "greet".into(),
            nodes: vec![
                n(
                    "greet",
                    NodeKind::Greet {
                        text: "Hello!".into(),
                    },
                ),
                n(
                    "advice",
                    NodeKind::PresentAdvice {
                        text: "Mind your back.".into(),
                    },
                ),
                n("choose", NodeKind::ChooseActivity),
                n("perform", NodeKind::PerformActivity),
                n(
                    "break",
                    NodeKind::BreakPrompt {
                        text: "Time for a short break.".into(),
                    },
                ),
                n(
                    "bye",
                    NodeKind::Farewell {
                        text: "Well done, goodbye!".into(),
                    },
                ),
                n("end", NodeKind::End),
            ],
            edges: vec![
                e("greet", "advice", Guard::Always),
                e("advice", "choose", Guard::Always),
                e("choose", "bye", Guard::PatientStopped),
                e("choose", "perform", Guard::Always),
                e(
                    "perform",
                    "break",
                    Guard::All {
                        guards: vec![
                            Guard::ElapsedAtLeast { seconds: break_at },
                            Guard::BreakNotTaken,
                            Guard::ElapsedBelow { seconds: length },
                        ],
                    },
                ),
                e("perform", "choose", Guard::ElapsedBelow { seconds: length }),
                e("perform", "bye", Guard::Always),
                e("break", "choose", Guard::ElapsedBelow { seconds: length }),
                e("break", "bye", Guard::Always),
                e("bye", "end", Guard::Always),
            ],
        }
    }

    pub(crate) fn plan(version: i64) -> Plan {
        let catalogue = catalogue();
        Plan {
            plan_version: version,
            patient_id: Uuid::nil(),
            goal: Some(PlanGoal {
                goal_id: Uuid::from_u128(7),
                goal_version: 1,
                advice_set: "pelvic_tilt".into(),
                target_groups: vec!["back".into()],
                advice_text: "Mind your back.".into(),
                session_length_s: 600.0,
                break_time_s: 300.0,
                sessions_per_day: 2,
                sessions_done_today: 0,
                steering: protocol::Steering::AdvisedFirst,
            }),
            graph: Some(graph(600.0, 300.0)),
            ranking: catalogue
                .iter()
                .enumerate()
                .map(|(i, c)| RankedOption {
                    option: c.id.clone(),
                    score: -(i as f64),
                    reasons: vec!["advised today".into()],
                })
                .collect(),
            model: None,
            catalogue,
        }
    }

    #[test]
    fn a_well_formed_plan_passes() {
        assert_eq!(check_plan(&plan(1)), Ok(()));
    }

    #[test]
    fn a_plan_whose_graph_fails_validation_is_refused() {
        let mut p = plan(2);
        p.graph.as_mut().unwrap().edges.retain(|e| e.from != "bye");
        assert!(matches!(check_plan(&p), Err(PlanError::Graph(_))));
    }

    #[test]
    fn a_goal_without_a_graph_is_refused() {
        let mut p = plan(2);
        p.graph = None;
        assert_eq!(check_plan(&p), Err(PlanError::MissingGraph));
    }

    #[test]
    fn a_ranking_outside_the_catalogue_is_refused() {
        let mut p = plan(2);
        p.ranking[0].option = "elbow.standing".into();
        assert_eq!(
            check_plan(&p),
            Err(PlanError::UnknownOption("elbow.standing".into()))
        );
    }

    #[test]
    fn the_cache_round_trips_and_a_missing_cache_is_none() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        assert_eq!(load(&dir).unwrap(), None);
        let cached = CachedPlan {
            plan: plan(3),
            etag: Some("\"p3\"".into()),
            fetched_at: OffsetDateTime::UNIX_EPOCH,
        };
        store(&dir, &cached).unwrap();
        assert_eq!(load(&dir).unwrap(), Some(cached));
    }

    #[test]
    fn a_corrupt_cache_is_reported_not_trusted() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = DataDir::open(tmp.path()).unwrap();
        fs::write(dir.plan_file(), b"{\"plan\": ").unwrap();
        assert_eq!(load(&dir).unwrap_err().kind(), io::ErrorKind::InvalidData);
    }
}
