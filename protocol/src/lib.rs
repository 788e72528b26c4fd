//! The `/api/v1` wire contract between the RobOTA server and the robot agent (SPEC §5).
//!
//! Plain serde types and the pure logic both sides must agree on (the execution graph and its
//! validation, the steering of a ranking by today's advice). No HTTP, database or async runtime here: the server and the agent both depend on
//! this crate, and nothing in it depends on either. With the `engine` feature, [`engine`] holds
//! the conversions between these types and the `orirl` engine's own records.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod btcpp;
#[cfg(feature = "engine")]
pub mod engine;
pub mod error;
pub mod graph;
pub mod plan;
pub mod session;
pub mod steering;

pub use error::ErrorBody;
pub use graph::{Edge, ExecutionGraph, GraphError, Guard, GuardContext, Node, NodeKind};
pub use plan::{
    CatalogueEntry, Heartbeat, Plan, PlanGoal, PlanModel, RankRequest, RankResponse, RankedOption,
    SessionState, StateActivity,
};
pub use session::{ActivityRecord, EndReason, EventKind, SessionEvent, SessionLog, SessionReceipt};
pub use steering::{Steering, steer};

/// Version of this wire contract; bumped on any incompatible change.
pub const PROTOCOL_VERSION: u32 = 1;

/// Name of the built-in activity catalogue and session MDP (SPEC §3).
pub const CATALOGUE_PREHAB_RSI: &str = "prehab-rsi";
