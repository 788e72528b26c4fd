//! ORIRL: Observational Repeated Inverse Reinforcement Learning (thesis ch. 4) for the
//! `prehab-rsi` session MDP (SPEC §3). Pure library: no HTTP, database, async runtime or wire
//! types; its inputs are its own records (the adapters from the `/api/v1` types are
//! `protocol::engine`, behind protocol's `engine` feature), and it keeps no process state.
//!
//! - [`features`]: the 54 named features in SPEC order, groups, variants, duration buckets,
//!   φ(s′) and the block centring used by reports; [`contrasts`]: the behavioural contrasts of θ
//!   that reports state (group appeal, standing, repetition, durations, session length);
//! - [`catalogue`], [`task`], [`trajectory`]: options, advice sets with their reward R_i, and
//!   session records (option, seconds, end) as trajectories (feature sums, observed choices);
//!   [`observation`]: a trajectory with the task it ran under;
//! - [`planner`]: V*/Q* under w·φ, exact through the reward's decomposition into a group, a
//!   variant and a duration part (beam search for the group part beyond ~675 s sessions);
//! - [`inference`]: max-margin ORIRL with Clarabel (eq. 4.5–4.6) and the default likelihood
//!   estimator, one module per phase, with per-iteration diagnostics; [`likelihood`]: Boltzmann
//!   NLL and baselines;
//! - [`prediction`]: the session-duration experiment of thesis Fig. 5.3;
//! - [`ranking`]: options scored by Q* with reasons in words, for the robot; a [`ranking::RankerCache`]
//!   its owner keeps;
//! - [`simulator`]: seeded synthetic patients with interpretable traits;
//! - [`drift`]: has the patient changed recently? (window vs whole history on held-out choices).
//!
//! Internal modules: `mnl` (the multinomial-logit objective and Hessian of the likelihood fit),
//! `newton` and `optimize` (Newton's method, L-BFGS), `qp` (the max-margin QP).
//!
//! ```
//! use orirl::{catalogue::Catalogue, features::Counts, ranking::rank, simulator::Traits, task::Task};
//! let task = &Task::prehab_tasks(600.0)[3];
//! let theta = Traits::preset("back_lover").unwrap().theta();
//! let ranked = rank(&Catalogue::prehab_rsi(), task, &theta, 1.0, &Counts::default()).unwrap();
//! assert_eq!(ranked[0].option, "back.standing");
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]
// Numeric code indexes parallel arrays (features, arms, buckets); iterators would obscure it.
#![allow(clippy::needless_range_loop)]

pub mod catalogue;
pub mod contrasts;
pub mod drift;
pub mod error;
pub mod features;
pub mod inference;
pub mod informative;
pub mod laplace;
pub mod likelihood;
mod mnl;
mod newton;
pub mod observation;
mod optimize;
pub mod planner;
pub mod prediction;
mod qp;
pub mod ranking;
pub mod simulator;
pub mod task;
pub mod trajectory;
pub mod uncertainty;

pub use error::{Error, Result};
