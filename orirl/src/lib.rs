//! ORIRL: Observational Repeated Inverse Reinforcement Learning (thesis ch. 4) for the
//! `prehab-rsi` session MDP (SPEC §3). Pure library: no HTTP, database or async runtime.
//!
//! - [`features`]: the 54 named features, groups, variants, duration buckets;
//! - [`catalogue`], [`task`], [`trajectory`]: the MDP's options, tasks with their reward R_i, and
//!   session logs as trajectories;
//! - [`planner`]: exact V*/Q* via the structural decomposition of the reward;
//! - [`inference`]: max-margin ORIRL with Clarabel and the likelihood estimator;
//! - [`prediction`], [`ranking`], [`simulator`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Numeric code indexes parallel arrays (features, arms, buckets); iterators would obscure it.
#![allow(clippy::needless_range_loop)]

pub mod catalogue;
pub mod error;
pub mod features;
pub mod inference;
mod lattice;
pub mod likelihood;
mod optimize;
pub mod planner;
pub mod prediction;
mod qp;
pub mod ranking;
pub mod simulator;
pub mod task;
pub mod trajectory;

pub use error::{Error, Result};
