//! The fault suite: real servers and real agents killed with `kill -9`, then the count (nothing
//! lost, nothing done twice). [`campaign`]: one server and four agents, random victims, on
//! SQLite or PostgreSQL (`ROBOTA_TEST_DB`); [`replicas`]: two servers and a worker process on
//! one PostgreSQL database, one server killed while it runs a job.
//!
//! CI runs a short campaign (`ROBOTA_FAULTS`, default 12 faults) on both backends; the full run
//! is `scripts/fault-campaign.sh` (120 faults, release build).
mod agents;
mod campaign;
mod claims;
mod replicas;
mod store;
