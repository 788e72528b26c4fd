//! The fault suite: real servers and real agents killed with `kill -9`, then the count (nothing
//! lost, nothing done twice). [`campaign`]: one server and four agents, random victims, on
//! SQLite or PostgreSQL (`ROBOTA_TEST_DB`).
//!
//! CI runs a short campaign (`ROBOTA_FAULTS`, default 12 faults) on both backends; the full run
//! is `scripts/fault-campaign.sh` (120 faults, release build).
mod agents;
mod campaign;
mod store;
